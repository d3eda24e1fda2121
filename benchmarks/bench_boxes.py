"""Virtual boxes and planning time (issue 21: 2,000 boxes at most 2x the time of none on the
same route). The same route is planned with 0, 200 and 2,000 small boxes placed away from its
global path (plus, with any boxes, a few beside it, inside the robot's reach), once with the
box broad phase (`robot._box_phase`) and once with the all-pairs peer (every robot shape
paired with every box, as before issue 21) in the same run.

Each row: the first plan after the boxes were added (map updates and the workspace's
collision set-up included), then the median time of `--reps` further local-plan iterations,
and its ratio to the same mode's 0-box row, in wall-clock and in process CPU time (the main
thread only waits, so that is the planner's: steadier than wall-clock on a loaded machine; it
includes the other threads' work, if any). Budgets are by work (no wall-clock guard), so
both modes do the same work and check the same states.

    python benchmarks/bench_boxes.py [--scene stairs10] [--counts 0,200,2000] [--reps 3]
                                     [--peer-max 2000]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import numpy as np

from hyperguider import Session
from hyperguider.planning import LocalPlannerParams
from hyperguider.robot import RobotWorkspace

CLEAR = 0.8
"""Metres (in the plane) every far box keeps from every global path point."""
NEAR = 0.35
"""Metres beside the path the near boxes stand: inside the legs' reach, off their way."""


def place_boxes(s: Session, n: int, seed: int) -> None:
    """`n` boxes of 4 cm away from the current global path, then (n > 0) four beside it."""
    if n == 0:
        return
    spec = s.world.spec
    path = spec.index_to_world(s.plan_global().cells)
    lo, hi = s.world.mesh.bounds
    rng = np.random.default_rng(seed)
    placed = 0
    while placed < n:
        p = rng.uniform(lo, hi)
        if np.min(np.linalg.norm(path[:, :2] - p[:2], axis=1)) < CLEAR:
            continue
        s.add_obstacle(p, [0.04, 0.04, 0.04], float(rng.uniform(0, 3)))
        placed += 1
    for f in (0.25, 0.5, 0.75):
        i = int(f * (len(path) - 1))
        d = path[min(i + 1, len(path) - 1)] - path[max(i - 1, 0)]
        side = np.array([-d[1], d[0], 0.0]) / max(float(np.linalg.norm(d[:2])), 1e-9)
        s.add_obstacle(path[i] + NEAR * side + [0, 0, 0.05], [0.04, 0.04, 0.04])


def run(scene: str, n: int, broadphase: bool, reps: int, seed: int) -> dict:
    RobotWorkspace.broadphase = broadphase
    try:
        params = LocalPlannerParams(time_budget_s=None)
        with Session(scene, autoplan=False, params=params) as s:
            place_boxes(s, n, seed)
            t0 = time.perf_counter()
            s.plan()
            s.wait()
            first = time.perf_counter() - t0
            times, cpu = [], []
            for _ in range(reps):
                c0 = time.process_time()
                s.plan()
                s.wait()
                cpu.append(time.process_time() - c0)
                times.append(s.snapshot().result.stats.time_s)
            st = s.snapshot().result.stats
            return {
                "first": first,
                "median": statistics.median(times),
                "cpu": statistics.median(cpu),
                "states": st.path_states,
                "requests": st.requests,
                "goal": st.reached_goal,
                "length": st.path_length_m,
            }
    finally:
        RobotWorkspace.broadphase = True


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--counts", default="0,200,2000")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--peer-max", type=int, default=2000, help="largest box count the all-pairs peer runs"
    )
    args = ap.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    print(
        f"# bench_boxes  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}"
        f"  load={os.getloadavg()[0]:.1f}  scene={args.scene}  reps={args.reps}"
    )
    print()
    print(
        "| mode | boxes | first plan s | s per iteration (median) | ratio to 0 boxes | "
        "CPU s per iteration | CPU ratio | states | requests | goal | length m |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for broadphase in (True, False):
        mode = "broad phase" if broadphase else "all pairs"
        base = None
        for n in counts:
            if not broadphase and n > args.peer_max:
                print(f"| {mode} | {n} | not run (--peer-max {args.peer_max}) |" + " |" * 8)
                continue
            r = run(args.scene, n, broadphase, args.reps, args.seed)
            base = (r["median"], r["cpu"]) if n == 0 else base
            ratio = f"{r['median'] / base[0]:.2f}" if base else "-"
            cpu_ratio = f"{r['cpu'] / base[1]:.2f}" if base else "-"
            print(
                f"| {mode} | {n} | {r['first']:.2f} | {r['median']:.2f} | {ratio} | "
                f"{r['cpu']:.2f} | {cpu_ratio} | "
                f"{r['states']} | {r['requests']} | {'yes' if r['goal'] else 'no'} | "
                f"{r['length']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
