"""Obstacle edit → new global path latency through the Session (issue: ≤ 100 ms on stairs10 at
5 cm), against a from-scratch peer in the same run: rebuild the maps (scene voxels + obstacle,
full standable recompute) and run scipy's C Dijkstra on the standable graph.

    python benchmarks/bench_replan.py [--edits 40] [--scene stairs10] [--voxel-size 0.05]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import threading
import time

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from hyperguider import Session
from hyperguider.mapping import ACTION_LENGTHS, ACTIONS, VoxelMap, standable_cells
from hyperguider.session import GlobalPathReady
from hyperguider.session.state import make_box


def _scratch_replan(world, box, start, goal) -> float:
    """Seconds for the non-incremental way: new voxel map + obstacle, full standable, Dijkstra."""
    t0 = time.perf_counter()
    vm = VoxelMap(world.voxels.grid())
    vm.clear_obstacles()
    vm.add_obstacle(box)
    stand = standable_cells(vm.occupied, world.spec, world.standability)
    cells = np.argwhere(stand)
    index = np.full(stand.shape, -1, dtype=np.int64)
    index[tuple(cells.T)] = np.arange(len(cells))
    rows, cols, wts = [], [], []
    shape = np.array(stand.shape)
    for a, length in zip(ACTIONS, ACTION_LENGTHS, strict=True):
        nb = cells + a
        ok = np.all((nb >= 0) & (nb < shape), axis=1)
        src = np.flatnonzero(ok)
        dst = index[tuple(nb[ok].T)]
        keep = dst >= 0
        rows.append(src[keep])
        cols.append(dst[keep])
        wts.append(np.full(int(keep.sum()), length))
    graph = csr_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
        shape=(len(cells), len(cells)),
    )
    dijkstra(graph, indices=int(index[start]))[int(index[goal])]
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--voxel-size", type=float, default=0.05)
    ap.add_argument("--edits", type=int, default=40)
    args = ap.parse_args()

    session = Session(args.scene, voxel_size=args.voxel_size, autoplan=True)
    session.wait()
    world = session.world
    latencies: list[float] = []
    seen = threading.Event()
    target = {"version": -1}

    def on_event(e) -> None:
        if isinstance(e, GlobalPathReady) and e.version == target["version"] and e.request == 1:
            seen.set()

    session.subscribe(on_event)
    oid = session.add_obstacle([0.6, 0.3, 0.3], [0.3, 0.3, 0.3])
    session.wait()
    rng = np.random.default_rng(0)
    boxes = []
    for _ in range(args.edits):
        centre = [rng.uniform(0.2, 2.4), rng.uniform(-0.5, 0.5), 0.35]
        seen.clear()
        t0 = time.perf_counter()
        session.move_obstacle(oid, centre)
        target["version"] = session.state.version
        if not seen.wait(10):
            raise SystemExit("no global path event within 10 s")
        latencies.append(time.perf_counter() - t0)
        boxes.append(make_box(centre, [0.3, 0.3, 0.3], 0.0))
        session.wait()
    start = world.snap(session.state.start, "start")
    goal = world.snap(session.state.goal, "goal")
    scratch = [_scratch_replan(world, b, start, goal) for b in boxes[: min(10, len(boxes))]]
    session.close()

    lat = np.array(latencies) * 1000
    p50, p95, pmax = np.percentile(lat, 50), np.percentile(lat, 95), lat.max()
    peer = float(np.median(scratch) * 1000)
    print(f"# bench_replan  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}")
    print(
        f"grid {world.spec.shape} at {world.spec.voxel_size} m, "
        f"standable {int(world.standable.sum())}"
    )
    print(
        "| scene | edits | edit→global path p50 ms | p95 ms | max ms "
        "| from-scratch + scipy Dijkstra ms | ratio |"
    )
    print("|---|---|---|---|---|---|---|")
    print(
        f"| {args.scene} @ {args.voxel_size} m | {len(lat)} | {p50:.1f} | {p95:.1f} | {pmax:.1f} "
        f"| {peer:.1f} | {peer / p50:.1f}× |"
    )


if __name__ == "__main__":
    main()
