"""How import, maps, A* and the learning loop grow with a building's area (issue 13, "Scale").

    PYTHONPATH=. python benchmarks/bench_scale.py                  # 10, 25 and 50 m buildings
    PYTHONPATH=. python benchmarks/bench_scale.py --sides 10 25 --peer

Each side runs in its own process (so peak RSS is that size's own) on the generated two-storey
building of `hyperguider.scene.building` (written to PLY files and imported through a scene
file, as a user's building would be), at 5 cm, with go1: start on the ground floor, goal in
the far room upstairs. Stages, each timed on its own with the peak resident memory seen
during it (sampled every 5 ms) and the process's high-water mark after it:

  import      load_scene of the TOML + PLY files
  voxelize    voxelize_meshes onto the planning grid
  standable   standable_cells (the numba column kernel); with --peer also the numpy rules
              (`_block_numpy`, the code path before issue 13) on the same occupancy
  weights     the terrain prior (support_prior: the cost arrays A* reads); with --peer also
              the dense path before issue 13 (support_terrain + terrain_prior's map)
  session     Session(...) until it can plan: all the maps above again (a new spec, so no
              cache), obstacle map, coarse guide, footholds' surface buckets, published
              standable copy; the collision BVH (coal, in tiles) builds meanwhile on
              another thread
  collision BVH after the session
              how much longer the BVH took (the first local plan waits for it)
  A* first    the first global plan for this goal (computes the coarse guide's distance
              field, which later plans to the same goal reuse)
  A*          one global plan start -> goal (median of 3 after that); with --peer also
              one exact search without the guide (the code path before issue 13)
  learn       Session.learn until converged (max 10 iterations)

The robot's URDF load is scene-independent and reported once. Each cell gives wall seconds,
CPU seconds of this process (steadier than wall time on a shared machine) and peak RSS.
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

_NUMPY_PEER_CELLS = 50_000_000
"""Larger grids skip the numpy standable peer: its temporaries need ~6 GiB more at 50 m."""


def _rss_mib() -> tuple[float, float]:
    """(current RSS, high-water mark) of this process in MiB, from /proc."""
    cur = hwm = 0.0
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                cur = int(line.split()[1]) / 1024
            elif line.startswith("VmHWM:"):
                hwm = int(line.split()[1]) / 1024
    return cur, hwm


class _Stage:
    """Times a block and records the highest RSS sampled while it ran."""

    def __init__(self, rows: dict, name: str) -> None:
        self.rows, self.name = rows, name

    def __enter__(self) -> _Stage:
        self.peak = _rss_mib()[0]
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._sample, daemon=True)
        self.thread.start()
        self.t0 = time.perf_counter()
        self.c0 = time.process_time()
        return self

    def _sample(self) -> None:
        while not self.done.wait(0.005):
            self.peak = max(self.peak, _rss_mib()[0])

    def __exit__(self, *exc) -> None:
        dt = time.perf_counter() - self.t0
        cpu = time.process_time() - self.c0
        self.done.set()
        self.thread.join()
        cur, hwm = _rss_mib()
        self.rows[self.name] = {
            "s": dt,
            "cpu_s": cpu,
            "peak_mib": max(self.peak, cur),
            "hwm_mib": hwm,
        }


def run_one(side: float, peer: bool, learn_iters: int) -> dict:
    """All stages for one building size, in this process."""
    from hyperguider import LocalPlannerParams, Session, load_robot
    from hyperguider.mapping import (
        PositionWeights,
        standable_cells,
        support_prior,
        support_terrain,
        terrain_prior,
        voxelize_meshes,
    )
    from hyperguider.mapping import standable as standable_mod
    from hyperguider.planning.world import planning_grid
    from hyperguider.scene import load_scene
    from hyperguider.scene.building import write_building

    rows: dict = {}
    info: dict = {"side": side}
    t = time.perf_counter()
    robot = load_robot("go1")  # cached: the Session below gets the same object
    info["robot_load_s"] = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        path = write_building(Path(tmp), side)
        info["generate_s"] = time.perf_counter() - t
        with _Stage(rows, "import"):
            scene = load_scene(path)
    info["triangles"] = int(sum(len(m.mesh.faces) for m in scene.meshes))
    vs = scene.voxel_size
    params = robot.standability(vs)
    spec = planning_grid(scene, params, vs)  # the grid PlanningWorld plans on
    info["grid"] = list(spec.shape)
    info["cells_M"] = float(np.prod(spec.shape)) / 1e6
    names = scene.terrain_names()
    with _Stage(rows, "voxelize"):
        grid = voxelize_meshes(
            [m.mesh for m in scene.meshes],
            vs,
            terrains=[names.index(m.terrain) for m in scene.meshes],
            fill=[m.fill for m in scene.meshes],
            spec=spec,
        )
    with _Stage(rows, "standable"):
        standable = standable_cells(grid.occupied, spec, params)
    info["standable_cells"] = int(standable.sum())
    if peer and spec.shape[0] * spec.shape[1] * spec.shape[2] <= _NUMPY_PEER_CELLS:
        with _Stage(rows, "standable (numpy peer)"):
            old = standable_mod._block_numpy(grid.occupied, spec, params)
        info["peer_equal"] = bool(np.array_equal(old, standable))
        del old
    costs = np.array([scene.terrains[n].cost for n in names], dtype=float)
    with _Stage(rows, "weights"):
        prior = support_prior(grid.occupied, grid.terrain, standable, costs)
    info["prior_weights"] = len(prior[0])
    if peer:
        with _Stage(rows, "weights (dense peer)"):
            ids = support_terrain(grid.occupied, grid.terrain, spec, params, standable)
            old_prior = terrain_prior(standable, ids, costs).to_arrays()
        info["peer_equal"] = info.get("peer_equal", True) and all(
            np.array_equal(a, b) for a, b in zip(prior, old_prior, strict=True)
        )
        del ids, old_prior
    del grid, standable, prior
    with _Stage(rows, "session"):
        # Builds its own maps again through the same functions (not cached: a new spec
        # object), so this stage is the whole Session setup; the rows above split it.
        # The default planner parameters: the 20 s iteration budget scales with the path's
        # length (`time_budget_ref_m`), which a 117 m path across the building needs.
        session = Session(scene, "go1", autoplan=False, params=LocalPlannerParams())
    rows["session"]["s_incl_maps"] = rows["session"]["s"]
    world = session.world
    with _Stage(rows, "collision BVH after the session"):
        _ = world.collision  # built on a background thread; the first local plan waits
    state = session.snapshot().state
    start, goal = state.start, state.goal
    with _Stage(rows, "A* first"):
        world.plan_global(start, goal)  # + the guide's distance field for this goal
    times, cpus, plan = [], [], None
    with _Stage(rows, "A*"):
        for _ in range(3):
            t, c = time.perf_counter(), time.process_time()
            plan = world.plan_global(start, goal)
            times.append(time.perf_counter() - t)
            cpus.append(time.process_time() - c)
    rows["A*"]["s"] = statistics.median(times)
    rows["A*"]["cpu_s"] = statistics.median(cpus)
    info["astar_expansions"] = int(plan.expansions)
    info["astar_cells"] = len(plan.cells)
    info["astar_length_m"] = float(np.linalg.norm(np.diff(plan.cells, axis=0), axis=1).sum() * vs)
    if peer:
        # The exact search (no coarse guide), what every grid used before issue 13.
        from hyperguider.planning.global_planner import GlobalPlanner

        exact = GlobalPlanner(world.standable, world.spec)
        weights = world.weights_for_search(PositionWeights())
        cells = (world.snap(start, "start"), [world.snap(goal, "goal")])
        with _Stage(rows, "A* (exact peer)"):
            ref = exact.plan(cells[0], cells[1], position_weights=weights)
        info["exact_expansions"] = int(ref.expansions)
        info["exact_length_m"] = float(
            np.linalg.norm(np.diff(ref.cells, axis=0), axis=1).sum() * vs
        )
    if learn_iters:
        with _Stage(rows, "learn"):
            result = session.learn(learn_iters)
        info["learn"] = {
            "converged": result.converged,
            "iterations": len(result.iterations),
            "requests": [it.requests for it in result.iterations],
            "reached": [it.reached_goal for it in result.iterations],
            "states": [it.path_states for it in result.iterations],
            "reasons": [it.partial_reason for it in result.iterations],
        }
    session.close()
    info["peak_mib"] = _rss_mib()[1]
    info["rows"] = rows
    return info


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sides", type=float, nargs="+", default=[10.0, 25.0, 50.0])
    ap.add_argument("--peer", action="store_true", help="also time the numpy standable rules")
    ap.add_argument("--learn", type=int, default=10, help="learning iterations (0: skip)")
    ap.add_argument("--child", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(run_one(args.child, args.peer, args.learn)))
        return
    print(f"# bench_scale  {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC  "
          f"{platform.platform()}  cpus={os.cpu_count()}")  # fmt: skip
    results = []
    for side in args.sides:
        load_before = _load()
        cmd = [sys.executable, __file__, "--child", str(side), "--learn", str(args.learn)]
        if args.peer:
            cmd.append("--peer")
        out = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if out.returncode != 0:
            print(f"side {side}: failed ({out.returncode})\n{out.stderr[-3000:]}")
            continue
        info = json.loads(out.stdout.strip().splitlines()[-1])
        info["load"] = f"{load_before} -> {_load()}"
        results.append(info)
        print(json.dumps(info), file=sys.stderr)
    stages = ["import", "voxelize", "standable", "standable (numpy peer)", "weights",
              "weights (dense peer)", "session", "collision BVH after the session",
              "A* first", "A*", "A* (exact peer)", "learn"]  # fmt: skip
    print()
    print(
        "| side | triangles | grid (M cells) | standable | " + " | ".join(stages) + " | peak RSS |"
    )
    print("|---|---|---|---|" + "---|" * len(stages) + "---|")
    for r in results:
        cells = []
        for s in stages:
            row = r["rows"].get(s)
            cells.append(
                "–"
                if row is None
                else f"{row['s']:.2f} s ({row['cpu_s']:.2f} cpu) / {row['peak_mib']:.0f} MiB"
            )
        print(
            f"| {r['side']:g} m | {r['triangles']:,} | {r['cells_M']:.0f} | "
            f"{r['standable_cells']:,} | " + " | ".join(cells) + f" | {r['peak_mib']:.0f} MiB |"
        )
    print()
    for r in results:
        ln = r.get("learn", {})
        print(
            f"- {r['side']:g} m: load {r['load']}; robot load {r['robot_load_s']:.2f} s; "
            f"generate {r['generate_s']:.2f} s; A* {r['astar_expansions']:,} expansions, "
            f"{r['astar_length_m']:.1f} m (exact: {r.get('exact_expansions', '–')} expansions, "
            f"{r.get('exact_length_m', float('nan')):.1f} m); learn {ln}; "
            f"peer equal {r.get('peer_equal')}"
        )


if __name__ == "__main__":
    main()
