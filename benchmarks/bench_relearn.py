"""Live re-learning: from a converged session on stairs10, one operator edit, then the learning
loop again until it converges. Per edit: iterations, requests in iteration 1, time from the
edit to converged, goal reached; and the same with the paper's learning rules beside it.

    python benchmarks/bench_relearn.py [--robot go1] [--rules ours|paper|both]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

from hyperguider import LocalPlannerParams, Session

# stairs10: treads x in [0, 3.0] (rise 0.10, y in [-0.6, 0.6]), landing at z 1.0 to x 4.2,
# start (-1, 0) on the ground, goal (3.6, 0) on the landing.
EDITS = {
    "box on the path (0.2 m, 5th tread)": ("box", (1.35, 0.0, 0.6), (0.2, 0.2, 0.2)),
    "box beside the path (0.3 m)": ("box", (-0.5, 0.3, 0.15), (0.3, 0.3, 0.3)),
    "low box beside the path (0.15 m)": ("box", (-0.5, 0.3, 0.075), (0.3, 0.3, 0.15)),
    "goal moved 0.35 m sideways": ("goal", (3.6, 0.35), None),
    "start moved 0.4 m sideways": ("start", (-1.0, 0.4), None),
    "box on the landing (0.3 m)": ("box", (2.95, 0.0, 1.15), (0.3, 0.3, 0.3)),
}


def apply(session: Session, kind: str, where, size) -> None:
    if kind == "box":
        session.add_obstacle(center=where, size=size)
    else:
        pose = session.state.goal if kind == "goal" else session.state.start
        target = (where[0], where[1], pose.xyz[2])
        (session.set_goal if kind == "goal" else session.set_start)(target, pose.yaw)


def run(robot: str | None, params: LocalPlannerParams) -> list[dict]:
    rows = []
    for name, (kind, where, size) in EDITS.items():
        with Session("stairs10", robot, autoplan=False, params=params) as s:
            base = s.learn(10)
            apply(s, kind, where, size)
            t0 = time.perf_counter()
            res = s.learn(10)
            dt = time.perf_counter() - t0
            its = res.iterations
            rows.append(
                {
                    "edit": name,
                    "base_converged": base.converged,
                    "converged": res.converged,
                    "reached": its[-1].reached_goal,
                    "iterations": len(its),
                    "requests_1": its[0].requests,
                    "requests": [it.requests for it in its],
                    "time_s": dt,
                    "weights": its[-1].position_weights + its[-1].action_weights,
                }
            )
    return rows


def table(rows: list[dict], title: str) -> str:
    out = [
        f"**{title}**",
        "",
        "| edit | converged | goal | iterations | requests (per iteration) | edit → converged s |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['edit']} | {'yes' if r['converged'] else 'no'} | "
            f"{'yes' if r['reached'] else 'no'} | {r['iterations']} | "
            f"{', '.join(map(str, r['requests']))} | {r['time_s']:.2f} |"
        )
    med = statistics.median(r["time_s"] for r in rows)
    total = sum(sum(r["requests"]) for r in rows)
    out.append(f"| **median / total requests** | | | | {total} | **{med:.2f}** |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robot", default=None)
    ap.add_argument("--rules", choices=("ours", "paper", "both"), default="both")
    args = ap.parse_args()
    print(
        f"# bench_relearn  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}"
        f"  load={os.getloadavg()[0]:.1f}"
    )
    if args.rules in ("ours", "both"):
        print(table(run(args.robot, LocalPlannerParams()), "HyperGuider's learning rules"))
        print()
    if args.rules in ("paper", "both"):
        rows = run(args.robot, LocalPlannerParams(paper_rules=True))
        print(table(rows, "the paper's learning rules (paper_rules=True)"))


if __name__ == "__main__":
    main()
