"""Autosave's cost to the operator: edits per second on a Session with an Autosaver, against
its peer, a synchronous `save_session` after every edit; plus the write rate the autosaver
holds under continuous edits (its goal: at most 1 / min_interval, at least one write per
min_interval while edits go on) and how long one edit waits while a write is stuck (goal: it
does not wait for the disk). These were timing asserts in tests/test_persist.py.

    python benchmarks/bench_autosave.py [--seconds 1.6] [--min-interval 0.5]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _app_scenes import tiny_scene  # noqa: E402

from hyperguider.session import Session, autosave, save_session  # noqa: E402


def _edits_for(session: Session, oid: int, seconds: float, after=None) -> int:
    t0 = time.perf_counter()
    i = 0
    while time.perf_counter() - t0 < seconds:
        i += 1
        session.move_obstacle(oid, [0.3, -0.5 + 1e-4 * (i % 1000), 0.15])
        if after is not None:
            after()
    return i


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.6)
    ap.add_argument("--min-interval", type=float, default=0.5)
    args = ap.parse_args(argv)
    problems = []
    with tempfile.TemporaryDirectory() as tmp, Session(tiny_scene(), autoplan=False) as s:
        oid = s.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])
        path = Path(tmp) / "a.hgsession"
        n_sync = _edits_for(s, oid, args.seconds, after=lambda: save_session(s, path))
        saver = s.autosave(path, delay=0.05, min_interval=args.min_interval)
        n_auto = _edits_for(s, oid, args.seconds)
        writes = saver.writes
        saver.close()
        print(
            f"edits in {args.seconds:g} s: autosave {n_auto} ({n_auto / args.seconds:.0f}/s), "
            f"save after every edit {n_sync} ({n_sync / args.seconds:.0f}/s)"
        )
        rounds = int(args.seconds / args.min_interval)
        lo, hi = rounds - 1, rounds + 1
        print(f"autosave writes during the edits: {writes} (goal {max(1, lo)}..{hi})")
        if not max(1, lo) <= writes <= hi:
            problems.append(f"{writes} writes in {args.seconds:g} s")
        # One edit while a write is stuck on the disk.
        release = threading.Event()
        real = autosave.save_session

        def stuck(*a, **k):
            release.wait(30)
            real(*a, **k)

        autosave.save_session = stuck
        try:
            saver = s.autosave(Path(tmp) / "b.hgsession", delay=0.0, min_interval=0.0)
            s.move_obstacle(oid, [0.3, -0.4, 0.15])
            time.sleep(0.1)
            t0 = time.perf_counter()
            s.move_obstacle(oid, [0.3, -0.45, 0.15])
            waited = time.perf_counter() - t0
            release.set()
            saver.close()
        finally:
            autosave.save_session = real
        print(f"one edit during a stuck write: {waited * 1000:.2f} ms (goal < 50 ms)")
        if waited >= 0.05:
            problems.append(f"an edit waited {waited * 1000:.0f} ms for the disk")
    print("ok" if not problems else "MISSED: " + "; ".join(problems))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
