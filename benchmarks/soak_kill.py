"""Kill soak: SIGKILL a journaling session mid-stream many times (>= 50, at random moments) and
check after each restart that no acknowledged edit was lost (tests/_kill_harness.py; the test
suite runs 4 rounds). Every `--torn-every`-th kill also appends a torn record to the journal
(cut short or garbage, as a power cut mid-append leaves it); the resume must drop it.

    python benchmarks/soak_kill.py [--kills 60] [--seed 1] [--plan]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _kill_harness import run_kills  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--torn-every", type=int, default=3)
    ap.add_argument("--plan", action="store_true", help="plan in the background (as serve does)")
    ap.add_argument("--max-window", type=float, default=1.0, help="latest kill time (s)")
    args = ap.parse_args(argv)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="hg-soak-kill-") as tmp:
        report = run_kills(
            args.kills,
            Path(tmp) / "work",
            seed=args.seed,
            plan=args.plan,
            window=(0.05, args.max_window),
            torn_every=args.torn_every,
        )
    print(
        f"{datetime.date.today()}  {platform.node()}  {os.cpu_count()} cores  load {load:.1f}  "
        f"seed {args.seed}  planning {'on' if args.plan else 'off'}"
    )
    print(report.summary())
    for line in report.failures:
        print("FAIL", line)
    return 1 if report.failures or report.lost else 0


if __name__ == "__main__":
    raise SystemExit(main())
