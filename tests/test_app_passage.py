"""The app shows the narrowest passage of the path on show (a marker and a line under the
status summary), and, when an obstacle shuts the way, a marker where the error says."""

from __future__ import annotations

import numpy as np
from _app_scenes import tiny_scene

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import Session, Status


def test_the_narrowest_passage_and_then_the_separating_gap_are_marked(tmp_path):
    session = Session(tiny_scene())
    app = OperatorApp(session=session, port=free_port(), export_dir=tmp_path)
    try:
        assert app.wait_drawn(300)
        # The tiny floor is 1.6 m wide (y -0.8..0.8) and the map one voxel wider each side;
        # its 0.1 m step box is one the feet step onto, so it narrows nothing.
        summary = app.controls.summary.content
        assert "narrowest passage (" in summary and "go1 needs 0.35 m" in summary, summary
        width = float(summary.split("m: ")[1].split(" m wide")[0])
        assert 1.55 <= width <= 1.75, summary
        assert "passage/marker" in app.passage_layer.handles
        # Two walls leave a 0.25 m gap at x = 0.5, narrower than go1's 0.35 m.
        session.add_obstacle((0.5, -0.475, 0.5), (0.1, 0.65, 1.0))
        session.add_obstacle((0.5, 0.475, 0.5), (0.1, 0.65, 1.0))
        assert app.wait_drawn(300)
        snap = session.snapshot()
        assert snap.status == Status.ERROR and "what separates them: the gap at" in snap.detail
        assert "the gap at" in app.controls.status.content
        marker = np.asarray(app.passage_layer.handles["passage/marker"].position)
        assert abs(marker[0] - 0.5) <= 0.15 and abs(marker[1]) <= 0.15, marker
        # Its panel toggle hides the marker and its label (the label can cover the path).
        app.set_layer("passage", False)
        assert not any(h.visible for h in app.passage_layer.handles.values())
        app.set_layer("passage", True)
        assert all(h.visible for h in app.passage_layer.handles.values())
    finally:
        app.close()


def test_an_impassable_verdict_is_marked_until_an_edit_clears_it(tmp_path):
    from hyperguider.session import verdict_in_force

    session = Session("corridor", autoplan=False)
    # Shut the first barrier's wall gap: only its S-passage is left, too tight for go1 to turn.
    box = session.add_obstacle((1.6, 1.125, 0.4), (1.0, 0.75, 0.8))
    session.set_goal((2.8, 0.0, 0.28))
    app = OperatorApp(session=session, port=free_port(), export_dir=tmp_path)
    try:
        result = session.learn(10)
        verdict = result.impassable
        assert verdict is not None
        assert app.wait_drawn(300)
        assert verdict.text in app.controls.status.content
        assert verdict.text in app.controls.summary.content
        marker = np.asarray(app.passage_layer.handles["passage/marker"].position)
        assert np.linalg.norm(marker[:2] - verdict.position[:2]) < 1e-6, marker
        # The operator's edit clears it: the marker goes, the line with it.
        session.remove_obstacle(box)
        assert app.wait_drawn(300)
        snap = session.snapshot()
        assert verdict_in_force(snap.result, snap.state.version) is None
        assert "⛔" not in app.controls.summary.content
        handle = app.passage_layer.handles.get("passage/marker")
        if handle is not None:
            assert np.linalg.norm(np.asarray(handle.position)[:2] - verdict.position[:2]) > 1e-6
    finally:
        app.close()
        session.close()
