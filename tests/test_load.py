"""Load: three websocket clients that speak viser's browser protocol send 1000 random gizmo
edits each (goal, start and obstacle-box drags, some with NaN/inf/huge values, zero
quaternions, poses off the map or in geometry, unknown gizmo names) in about 10 s to a real
OperatorApp. Afterwards the server must be alive and serving, nothing may have been logged as
an error or printed as a traceback, memory must have stayed bounded, and the plan on show must
be the one a fresh headless session computes for the final state.

How the final plan is compared (tests/_ws_client.py, `_final_check`): a new client parks the
boxes beside the start-goal line and moves start, then (once the app is idle, so that the
learned weights W are the ones the next plan starts from) the goal back to the scene's own
poses. For that last version:
- the first global plan (A* on the incrementally updated map with W) must equal, cell for cell,
  the first global plan of a brand-new Session restored to the same EditState with W;
- the local path must match the fresh one (same length and outcome, trunk positions to 1 µm:
  coal's cached GJK guesses make contact points history-dependent in the last bits, so the
  learned weights themselves are not compared bit for bit);
- the app must have drawn exactly that result, and the new client must have been sent it as
  the /path/global line segments.
The burst's numbers (edits/s held, replan latency = edit applied → first GlobalPathReady of
that version) are printed for docs/benchmarks.md.
"""

from __future__ import annotations

import numpy as np
import pytest
from _app_scenes import tiny_scene
from _ws_client import ErrorMonitor, LoadReport, run_load

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import Session

pytestmark = pytest.mark.slow


def _segments(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    """One load run on the tiny scene; its report, final check, monitor and the scene's poses."""
    with ErrorMonitor() as monitor:
        session = Session(tiny_scene())
        home = (
            session.world.seat(session.scene.start).position,
            session.world.seat(session.scene.goal).position,
        )
        app = OperatorApp(
            session=session, port=free_port(), export_dir=tmp_path_factory.mktemp("exports")
        )
        try:
            report, final = run_load(
                app, clients=3, edits=1000, seconds=10.0, garbage=0.05, boxes=3, seed=7
            )
            spec = app.session.world.spec
        finally:
            app.close()
    print()
    print(report.summary())
    print(LoadReport.HEADER)
    print(report.markdown_row())
    return report, final, monitor, home, spec


def test_server_handled_every_message_and_logged_no_error(loaded):
    report, _, monitor, _, _ = loaded
    assert monitor.errors == []
    assert report.edits == 3000
    assert 0.02 < report.garbage / report.edits < 0.1
    # Every message for a real gizmo reached the app's callbacks. (How fast, the rate held and
    # the replan latency, are speed goals: benchmarks/soak_server.py checks and prints them.)
    assert report.handled == report.expected
    # Edits reached the session (coalesced per gizmo by the edit pump) and were replanned.
    assert report.versions > 1
    assert report.replanned >= 1
    assert np.all(np.isfinite(report.latencies_s)) and np.all(report.latencies_s >= 0)


def test_memory_stayed_bounded(loaded):
    report = loaded[0]
    assert report.rss_peak_mb - report.rss_before_mb < 300
    assert report.rss_after_mb - report.rss_before_mb < 300


def test_new_client_and_edit_after_the_load(loaded):
    _, final, _, (start, goal), _ = loaded
    assert np.allclose(final.state.start.position, start, atol=1e-9)
    assert np.allclose(final.state.goal.position, goal, atol=1e-9)
    assert final.session_result is not None
    assert final.session_result.version == final.version


def test_final_plan_on_show_equals_a_fresh_headless_plan(loaded):
    _, final, _, _, spec = loaded
    assert final.first_global is not None and final.fresh_first_global is not None
    assert np.array_equal(final.first_global, final.fresh_first_global)

    mine, fresh = final.session_result, final.fresh_result
    assert fresh is not None
    assert final.session_failure == final.fresh_failure
    assert mine.stats.reached_goal == fresh.stats.reached_goal
    assert mine.stats.path_states == fresh.stats.path_states
    a = np.array([s.position for s in mine.states])
    b = np.array([s.position for s in fresh.states])
    assert np.allclose(a, b, atol=1e-6, rtol=0)

    # What the app drew and what a newly connected browser was sent is that result.
    assert final.drawn_version == final.version
    cells = np.asarray(mine.global_plan.cells)
    assert final.client_global is not None
    assert np.allclose(final.client_global, _segments(spec.index_to_world(cells)), atol=1e-6)


def test_wrong_length_pose_from_a_client_does_not_break_redraws(tmp_path):
    import asyncio

    from _ws_client import ViserWsClient

    async def send_bad(url: str) -> None:
        bad = await ViserWsClient.connect(url)
        other = await ViserWsClient.connect(url)
        await bad.drag("/edit/goal", phase="start")
        await bad.send(
            {
                "type": "TransformControlsUpdateMessage",
                "name": "/edit/goal",
                "wxyz": (1.0, 0.0, 0.0, 0.0),
                "position": (1.4, 0.0, 0.28, 5.0),
                "owner": "",
            }
        )
        await bad.drag("/edit/goal", phase="end")
        await asyncio.sleep(0.5)
        assert other.closed_reason is None
        await bad.close()
        await other.close()

    with ErrorMonitor() as monitor:
        app = OperatorApp(session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path)
        try:
            assert app.wait_drawn(300)
            asyncio.run(send_bad(app.url))
            assert app.wait_drawn(300)
        finally:
            app.close()
    assert [e for e in monitor.errors if "hyperguider" in e] == []
