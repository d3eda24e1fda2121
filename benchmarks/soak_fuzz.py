"""Fuzz soak: run the generators of tests/test_fuzz.py for minutes instead of seconds.

The test suite runs ~540 fixed (derandomized) cases so CI stays fast and stable; this script
draws fresh random cases until the time is up, round-robin over the four generators (scene
descriptions, mesh files, session edits, session files), then prints how many cases ran and
how they ended. A case that breaks a rule (an exception other than HyperGuiderError, an
inconsistent session, a planner crash, a changed file) is shrunk by hypothesis, printed, and
the script exits with status 1.

    python benchmarks/soak_fuzz.py --minutes 10
    python benchmarks/soak_fuzz.py --minutes 2 --only edits files
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import traceback
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import test_fuzz as tf  # noqa: E402  (the generators and checks live with the tests)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

GENERATORS = ("scenes", "meshes", "edits", "files")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0, help="how long to run (default 5)")
    ap.add_argument("--chunk", type=int, default=50, help="cases per generator per round")
    ap.add_argument("--only", nargs="+", choices=GENERATORS, default=list(GENERATORS))
    ap.add_argument("--thousands", action="store_true", help="also run the 2000-box check once")
    args = ap.parse_args(argv)
    if not (args.minutes > 0 and args.chunk > 0):
        ap.error("--minutes and --chunk must be positive")

    work = Path(tempfile.mkdtemp(prefix="hyperguider-soak-"))
    mesh_dir = tf.make_mesh_files(work / "meshes")
    fs = tf.FuzzSession()
    doc = tf.make_session_doc(fs, work)
    blob_path = work / "fuzzed-session.json"
    outcomes: dict[str, Counter] = {g: Counter() for g in GENERATORS}
    soak = settings(tf.FUZZ, derandomize=False, max_examples=args.chunk)

    @soak
    @given(data=tf.scene_dicts)
    def scenes(data):
        outcomes["scenes"][tf.check_scene_dict(data, mesh_dir)] += 1

    @soak
    @given(
        file=st.sampled_from([*tf.MESH_FILES, "missing.obj"]), scale=tf.nasty | st.floats(0.01, 3)
    )
    def meshes(file, scale):
        data = {
            "scene": {
                "start": {"position": [0.2, 0.2, 0.5]},
                "goal": {"position": [0.8, 0.8, 0.5]},
            },
            "mesh": [{"file": file, "scale": scale}],
        }
        outcomes["meshes"][tf.check_scene_dict(data, mesh_dir)] += 1

    @soak
    @given(ops=st.lists(tf.operations, min_size=1, max_size=8))
    def edits(ops):
        for outcome in fs.run(ops):
            outcomes["edits"][outcome] += 1
        outcomes["edits"]["(sequences)"] += 1

    @soak
    @given(blob=tf.session_blobs(doc))
    def files(blob):
        outcomes["files"][tf.check_session_bytes(blob, blob_path)] += 1

    runners = {"scenes": scenes, "meshes": meshes, "edits": edits, "files": files}
    if args.thousands:
        print("thousands of boxes:", tf.check_thousands(fs.session.scene), flush=True)
    t0 = time.monotonic()
    end = t0 + args.minutes * 60
    rounds, last_report = 0, t0
    try:
        while time.monotonic() < end:
            for name in args.only:
                runners[name]()
                if time.monotonic() >= end:
                    break
            rounds += 1
            if time.monotonic() - last_report > 30:
                last_report = time.monotonic()
                _report(outcomes, args.only, time.monotonic() - t0, rounds)
    except Exception:
        traceback.print_exc()
        _report(outcomes, args.only, time.monotonic() - t0, rounds)
        print("FAILED: a generated case broke a rule (shrunk example above)")
        return 1
    finally:
        fs.session.close()
    _report(outcomes, args.only, time.monotonic() - t0, rounds)
    print("OK: every case ended in a valid result or a HyperGuiderError")
    return 0


def _report(outcomes: dict[str, Counter], names: list[str], elapsed: float, rounds: int) -> None:
    total = sum(sum(c.values()) for n, c in outcomes.items() if n != "edits")
    total += outcomes["edits"]["(sequences)"]
    print(f"--- {elapsed:.0f} s, {rounds} rounds, {total} cases", flush=True)
    for name in names:
        counts = outcomes[name]
        parts = ", ".join(f"{k} {v}" for k, v in counts.most_common())
        print(f"  {name:7s} {parts}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
