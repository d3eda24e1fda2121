"""Soak the operator app: websocket clients that speak viser's browser protocol drag the start,
goal and obstacle-box gizmos of a real OperatorApp at a fixed rate (some edits garbage: NaN,
inf, huge values, zero quaternions, poses off the map or in geometry, unknown gizmo names),
round after round, for minutes. Then a new client makes two last edits and the plan on show is
compared with a fresh headless plan of the final state (see tests/test_load.py).

Prints one summary line per round (RSS, to see that memory stays bounded), the run's summary,
and a markdown table row for docs/benchmarks.md. Exit status 1 when anything was logged as an
error, a message was lost, the final plan differs, or a speed goal was missed: at least 200
edits/s held (or two thirds of the offered rate), messages drained within 2 s of the burst,
median edit → replan latency under 1 s.

    python benchmarks/soak_server.py                      # 3 clients x 1000 edits in 10 s, tiny
    python benchmarks/soak_server.py --scene stairs10 --minutes 5
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from _app_scenes import tiny_scene  # noqa: E402
from _ws_client import ErrorMonitor, LoadReport, run_load  # noqa: E402

from hyperguider.app import OperatorApp, free_port  # noqa: E402
from hyperguider.session import Session  # noqa: E402


def compare(final, spec) -> list[str]:
    """What differs between the plan on show and the fresh headless plan (empty: nothing)."""
    bad = []
    if final.first_global is None or final.fresh_first_global is None:
        bad.append("no first global plan for the final version")
    elif not np.array_equal(final.first_global, final.fresh_first_global):
        bad.append("first global plan differs from the fresh one")
    mine, fresh = final.session_result, final.fresh_result
    if final.session_failure != final.fresh_failure:
        bad.append(f"failure differs: {final.session_failure!r} vs {final.fresh_failure!r}")
    if (mine is None) != (fresh is None):
        bad.append("one of the two plans has no result")
    elif mine is not None:
        if mine.stats.path_states != fresh.stats.path_states:
            bad.append(f"local path {mine.stats.path_states} vs {fresh.stats.path_states} states")
        else:
            a = np.array([s.position for s in mine.states]).reshape(-1, 3)
            b = np.array([s.position for s in fresh.states]).reshape(-1, 3)
            if not np.allclose(a, b, atol=1e-6, rtol=0):
                bad.append(f"local path differs by up to {np.abs(a - b).max():.2e} m")
        if final.drawn_version != final.version:
            bad.append(f"drawn version {final.drawn_version} != state version {final.version}")
        if mine.global_plan is not None and final.client_global is not None:
            p = spec.index_to_world(np.asarray(mine.global_plan.cells)).astype(np.float32)
            want = np.stack([p[:-1], p[1:]], axis=1)
            if final.client_global.shape != want.shape or not np.allclose(
                final.client_global, want, atol=1e-6
            ):
                bad.append("the new client was not sent the drawn global path")
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="tiny", help="'tiny' (the tests' scene) or a scene name")
    ap.add_argument("--clients", type=int, default=3)
    ap.add_argument("--edits", type=int, default=1000, help="edits per client per round")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of one round")
    ap.add_argument("--minutes", type=float, default=0.0, help="repeat rounds this long")
    ap.add_argument("--garbage", type=float, default=0.05, help="fraction of bad edits")
    ap.add_argument("--boxes", type=int, default=3, help="obstacle boxes added by 'Add box'")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if not (1 <= args.clients <= 32 and args.edits >= 1 and args.seconds > 0):
        ap.error("--clients must be 1..32, --edits >= 1, --seconds > 0")
    if not (0 <= args.garbage <= 1 and 0 <= args.boxes <= 50 and args.minutes >= 0):
        ap.error("--garbage must be 0..1, --boxes 0..50, --minutes >= 0")
    rounds = max(1, int(round(args.minutes * 60 / args.seconds)))

    t0 = time.perf_counter()
    with ErrorMonitor() as monitor, tempfile.TemporaryDirectory() as tmp:
        scene = tiny_scene() if args.scene == "tiny" else args.scene
        session = Session(scene)
        app = OperatorApp(session=session, port=free_port(), export_dir=Path(tmp))
        print(f"{session.scene.name}: ready in {time.perf_counter() - t0:.1f} s", flush=True)
        try:
            report, final = run_load(
                app,
                clients=args.clients,
                edits=args.edits,
                seconds=args.seconds,
                garbage=args.garbage,
                boxes=args.boxes,
                seed=args.seed,
                rounds=rounds,
                settle_timeout=600.0,
                progress=lambda s: print(s, flush=True),
            )
            spec = app.session.world.spec
        finally:
            app.close()
    report.errors = list(monitor.errors)
    problems = compare(final, spec)
    if report.handled != report.expected:
        problems.append(f"server handled {report.handled} of {report.expected} messages")
    # The speed goals (moved here from tests/test_load.py, which checks only behaviour).
    offered = args.clients * args.edits / args.seconds
    if report.edits_per_s < min(200.0, 0.66 * offered):
        problems.append(f"held {report.edits_per_s:.0f} edits/s of {offered:.0f} offered")
    if report.drain_s >= 2.0:
        problems.append(f"messages took {report.drain_s:.1f} s to drain after the burst (>= 2)")
    if len(report.latencies_s) and report.latency_ms(50) >= 1000:
        problems.append(f"median replan latency {report.latency_ms(50):.0f} ms (>= 1000)")
    print(report.summary())
    for e in report.errors[:20]:
        print("  error:", e)
    print("final plan vs fresh headless plan:", "equal" if not problems else "; ".join(problems))
    print()
    print(LoadReport.HEADER)
    print(report.markdown_row())
    return 1 if problems or report.errors else 0


if __name__ == "__main__":
    sys.exit(main())
