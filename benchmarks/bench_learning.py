"""The paper's Table I experiment, timed: the learning loop on stairs10 with no operator input,
beside the paper's own numbers (Unity/C#, 27.1 s for iteration 1 and 39.7 s in all).

    python benchmarks/bench_learning.py [--scene stairs10] [--robot go1] [--repeat 3]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import numpy as np

from hyperguider import LocalPlannerParams, Session

PAPER = {"first_s": 27.1, "total_s": 39.7, "iterations": 5}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--robot", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--max-iterations", type=int, default=10)
    ap.add_argument("--paper-rules", action="store_true", help="learn with the paper's rules")
    args = ap.parse_args()
    params = LocalPlannerParams(paper_rules=args.paper_rules)

    t0 = time.perf_counter()
    session = Session(args.scene, args.robot, autoplan=False, params=params)
    setup = time.perf_counter() - t0
    firsts, totals, last = [], [], None
    for _ in range(args.repeat):
        session.reset_weights()
        session.wait()
        result = session.learn(args.max_iterations)
        firsts.append(result.iterations[0].time_s)
        totals.append(result.total_time_s)
        last = result
    session.close()

    print(
        f"# bench_learning  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}"
    )
    rules = "the paper's" if args.paper_rules else "HyperGuider's"
    print(
        f"scene {args.scene}, robot {session.robot.name}, {rules} learning rules, "
        f"setup (load + maps) {setup:.2f} s"
    )
    print(last.table())
    f, t = float(np.median(firsts)), float(np.median(totals))
    print()
    print("| run | iteration 1 s | all iterations s | iterations | converged |")
    print("|---|---|---|---|---|")
    print(
        f"| HyperGuider (median of {args.repeat}) | {f:.3f} | {t:.3f} | {len(last.iterations)} "
        f"| {'yes' if last.converged else 'no'} |"
    )
    print(
        f"| paper (Unity, Table I) | {PAPER['first_s']} | {PAPER['total_s']} "
        f"| {PAPER['iterations']} | yes |"
    )
    print(f"| ratio paper / ours | {PAPER['first_s'] / f:.0f}× | {PAPER['total_s'] / t:.0f}× | | |")


if __name__ == "__main__":
    main()
