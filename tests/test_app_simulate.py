"""The app's Simulate button: the replay runs in a worker thread (the event loop stays free),
shows progress and draws the simulated trunk's
trace beside the plan. The replay is cut to 0.2 simulated seconds (200 physics steps)."""

from __future__ import annotations

import pytest
from _app_scenes import tiny_scene

pytest.importorskip("mujoco")

from hyperguider.app import OperatorApp, free_port  # noqa: E402
from hyperguider.app._simulate import TRACE_NODE  # noqa: E402
from hyperguider.errors import SimulationError  # noqa: E402
from hyperguider.session import Session  # noqa: E402


def test_simulate_button_runs_off_the_loop_and_draws_the_trace(tmp_path, monkeypatch):
    session = Session(tiny_scene(), autoplan=False)
    app = OperatorApp(session=session, port=free_port(), export_dir=tmp_path)
    try:
        with pytest.raises(SimulationError, match="no completed plan"):
            app.simulate()
        session.learn(1)
        assert app.wait_drawn(300)
        seen, real = [], session.simulate

        def short(**kw):
            progress = kw.pop("progress")
            return real(max_sim_s=0.2, progress=lambda f: (seen.append(f), progress(f)), **kw)

        monkeypatch.setattr(session, "simulate", short)
        thread = app.simulate()
        assert thread.name == "hyperguider-simulate" and thread.daemon
        thread.join(120)
        assert not thread.is_alive()
        report = app.sim_report
        assert report is not None and report.sim_time_s == pytest.approx(0.2, abs=0.002)
        assert seen and seen[-1] == 1.0 and seen == sorted(seen)
        assert "physics:" in app.controls.sim_result.content
        assert not app.controls.sim_progress.visible
        assert TRACE_NODE in app.server.scene._handle_from_node_name
    finally:
        app.close()
        session.close()
