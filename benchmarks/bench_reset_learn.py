"""After "Reset weights", "Learn" on stairs10 with one box mid-staircase (issue 11 saw no
convergence in 10 iterations): the operator's sequence as the app runs it — learning on each
committed edit while the box is placed, then reset, then Learn (10 iterations) — for a few
box positions on the staircase; iterations to converge, requests per iteration, time. The peer
in the same run: the same Learn on a fresh session that never learned (nothing to reset).

    python benchmarks/bench_reset_learn.py [--robot go1] [--max-iterations 10]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _browser_view import machine  # noqa: E402

from hyperguider import Session  # noqa: E402

# stairs10: treads x in [0, 3.0], rise 0.10 per 0.3 m (the 5th tread's top is z 0.5),
# y in [-0.6, 0.6]; boxes of 0.2 m standing on a tread.
BOXES = {
    "0.2 m box on the 5th tread, on the path": ((1.35, 0.0, 0.6), (0.2, 0.2, 0.2)),
    "0.2 m box on the 4th tread, 0.2 m off": ((1.05, 0.2, 0.5), (0.2, 0.2, 0.2)),
    "0.3 m box on the 6th tread, 0.15 m off": ((1.65, -0.15, 0.75), (0.3, 0.3, 0.3)),
}


def run(robot: str | None, n: int) -> list[dict]:
    rows = []
    for name, (center, size) in BOXES.items():
        with Session("stairs10", robot, autoplan=True) as s:
            s.learn_on_edit = n  # as the app: every committed edit learns
            oid = s.add_obstacle(center, size)
            s.move_obstacle(oid, (center[0], center[1] + 0.05, center[2]))  # a drag's commit
            s.move_obstacle(oid, center)
            assert s.wait(900)
            before = len(s.position_weights) + len(s.action_weights)
            s.reset_weights()
            t0 = time.perf_counter()
            res = s.learn(n)
            dt = time.perf_counter() - t0
        with Session("stairs10", robot, autoplan=False) as fresh:
            fresh.add_obstacle(center, size)
            t1 = time.perf_counter()
            peer = fresh.learn(n)
            dt_peer = time.perf_counter() - t1
        rows.append(
            {
                "box": name,
                "weights_before_reset": before,
                "converged": res.converged,
                "reached": res.iterations[-1].reached_goal,
                "iterations": len(res.iterations),
                "requests": [it.requests for it in res.iterations],
                "time_s": dt,
                "peer": (peer.converged, len(peer.iterations), dt_peer),
            }
        )
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default=None)
    ap.add_argument("--max-iterations", type=int, default=10)
    args = ap.parse_args()
    rows = run(args.robot, args.max_iterations)
    print(f"\nstairs10, robot {args.robot or 'go1'}, {machine()}\n")
    print(
        "| box | weights before reset | converged | goal | iterations | requests per iteration "
        "| s | fresh session: converged / iterations / s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        pc, pn, pt = r["peer"]
        print(
            f"| {r['box']} | {r['weights_before_reset']} | {'yes' if r['converged'] else 'no'} "
            f"| {'yes' if r['reached'] else 'no'} | {r['iterations']} "
            f"| {', '.join(map(str, r['requests']))} | {r['time_s']:.2f} "
            f"| {'yes' if pc else 'no'} / {pn} / {pt:.2f} |"
        )


if __name__ == "__main__":
    main()
