"""Every built-in robot crawling one scene (default stairs10, `LocalPlannerParams.gait="crawl"`):
the learning loop to convergence, the final path exported and replayed by the independent
validator (tests/path_validator.py, every rule in `RULES`), and the counts that say what one
iteration costs (states, check calls). One robot at a time; a row per robot.

    python benchmarks/bench_crawl.py [--scene stairs10] [--robots go1,a1,...] [--iterations 10]
        [--gait crawl|paper] [--budget S] [--json OUT]

Times are wall-clock on whatever machine runs it: say whether it was loaded.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from path_validator import RULES, validate_path  # noqa: E402

from hyperguider import Session  # noqa: E402
from hyperguider.planning.local_types import gait_params  # noqa: E402
from hyperguider.planning.timing import state_times  # noqa: E402
from hyperguider.robot import list_robots  # noqa: E402


def run_robot(scene: str, robot: str, iterations: int, gait: str, budget: float | None) -> dict:
    """One robot's row: convergence, states, every rule's failing-state count, the worst COM
    margin and largest planted-leg joint jump the validator measured, and the cost."""
    params = replace(gait_params(gait), time_budget_s=budget)
    t0 = time.perf_counter()
    with Session(scene, robot, autoplan=False, params=params) as s:
        result = s.learn(iterations)
        its = result.iterations
        row: dict = {
            "robot": robot,
            "gait": gait,
            "converged": bool(result.converged),
            "reached": bool(its[-1].reached_goal),
            "iterations": len(its),
            "requests": [int(it.requests) for it in its],
            "states": int(its[-1].path_states),
            "path_m": round(float(its[-1].path_length_m), 2),
            "iteration_s": [round(float(it.time_s), 2) for it in its],
            "learning_s": round(float(result.total_time_s), 2),
            "reason": its[-1].partial_reason,
        }
        if s.snapshot().result is None or not s.snapshot().result.states:
            return row
        with tempfile.TemporaryDirectory() as tmp:
            out = s.export(Path(tmp) / "path.json")
            doc = json.loads(out.read_text())
        report = validate_path(doc, scene=s.scene.path, rules=RULES)
        row["failing"] = {r: len(report.failing(r)) for r in RULES}
        row["first_failures"] = [str(f) for f in report.failures[:5]]
        row["worst_com_margin_cm"] = round(report.worst_com_margin * 100, 2)
        row["max_joint_jump_rad"] = round(report.largest_joint_jump, 3)
        row["deepest_foot_mm"] = round(report.worst_foot_penetration * 1000, 2)
        try:
            times = state_times(s.robot, s.snapshot().result.states)
            row["execution_s"] = round(float(times[-1]), 1)
        except Exception as exc:  # noqa: BLE001 - the row still says the rest
            row["execution_s"] = f"n/a ({exc})"
    row["wall_s"] = round(time.perf_counter() - t0, 1)
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--robots", default=",".join(name for name, _ in list_robots()))
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--gait", default="crawl", choices=("crawl", "paper"))
    ap.add_argument(
        "--budget", type=float, default=None, help="seconds per iteration (default: none)"
    )
    ap.add_argument("--json", help="append each row as a JSON line here")
    args = ap.parse_args()
    print(
        f"# bench_crawl  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}"
        f"  load={os.getloadavg()[0]:.1f}  scene={args.scene}  gait={args.gait}"
    )
    print()
    print(
        "| robot | converged | goal | iterations | states | failing states per rule | "
        "worst COM margin cm | max joint jump rad | deepest foot mm | last iteration s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        row = run_robot(args.scene, robot, args.iterations, args.gait, args.budget)
        fails = row.get("failing", {})
        bad = ", ".join(f"{r} {n}" for r, n in fails.items() if n) or "none"
        print(
            f"| {robot} | {'yes' if row['converged'] else 'no'} | "
            f"{'yes' if row['reached'] else 'no'} | {row['iterations']} | {row['states']} | "
            f"{bad} | {row.get('worst_com_margin_cm', '-')} | "
            f"{row.get('max_joint_jump_rad', '-')} | {row.get('deepest_foot_mm', '-')} | "
            f"{row['iteration_s'][-1]} |",
            flush=True,
        )
        if args.json:
            with open(args.json, "a") as fh:
                fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
