"""The operator app's wiring without a browser: the same handlers the GUI and gizmos call,
checked against the Session and the scene handles the app keeps."""

from __future__ import annotations

import json
import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from _app_scenes import tiny_scene

from hyperguider.app import OperatorApp, _edit_layer, free_port
from hyperguider.app._gizmo_key import GOAL, START, GizmoKey
from hyperguider.errors import SessionError
from hyperguider.session import Session


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    session = Session(tiny_scene())
    a = OperatorApp(
        session=session, port=free_port(), export_dir=tmp_path_factory.mktemp("exports")
    )
    assert a.wait_drawn(300)
    yield a
    a.close()


def _settle(app) -> None:
    assert app.edit_layer.pump.flush(10)
    assert app.wait_drawn(300)


def test_binds_loopback_and_draws_every_layer(app):
    assert app.server.get_host() == "127.0.0.1"
    assert len(app.scene_layer.handles) == len(app.session.scene.meshes)
    assert {START, GOAL} <= set(app.edit_layer.gizmos)
    snap = app.session.snapshot()
    assert snap.result is not None
    assert app.path_layer.drawn_version == snap.state.version
    assert {"global", "local_line", "local_poses", "footholds"} <= set(app.path_layer.handles)
    assert app.robot_layer.viser_urdf is not None
    assert sorted(app.robot_layer.perm.tolist()) == list(range(12))
    assert app.controls.plots.rows == len(snap.history) >= 1
    assert "idle" in app.controls.status.content


def test_goal_drag_end_replans_and_redraws(app):
    before = app.session.state.version
    app.edit_layer.drag(GOAL, (1.4, 0.3, 0.28), (math.cos(0.2), 0, 0, math.sin(0.2)), "end")
    _settle(app)
    state = app.session.state
    assert state.version == before + 1
    assert state.goal.position[1] == pytest.approx(0.3)
    assert state.goal.yaw == pytest.approx(0.4)
    assert app.path_layer.drawn_version == state.version
    assert np.linalg.norm(app.path_layer.global_points[-1][:2] - [1.4, 0.3]) < 0.1


def test_drag_updates_are_coalesced_to_a_bounded_rate(app):
    sent = app.edit_layer.pump.sent
    v0 = app.session.state.version
    t0 = time.monotonic()
    app.edit_layer.drag(GOAL, None, None, "start")
    for k in range(30):
        app.edit_layer.drag(GOAL, (1.4, 0.3 - 0.01 * k, 0.28), (1, 0, 0, 0), "update")
    app.edit_layer.drag(GOAL, (1.4, -0.2, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    elapsed = time.monotonic() - t0
    n = app.edit_layer.pump.sent - sent
    assert n <= 2 + elapsed / app.edit_layer.pump.interval
    assert n < 10
    assert app.session.state.goal.position[1] == pytest.approx(-0.2)
    # The updates were previews; only the drag's end (and a rested pose) is an edit.
    assert 1 <= app.session.state.version - v0 <= 1 + elapsed / _edit_layer.REST_S


def test_a_drag_previews_and_commits_when_let_go_or_rested(app, monkeypatch):
    monkeypatch.setattr(_edit_layer, "REST_S", 60.0)  # no rest commit in this part
    v0, history = app.session.state.version, app.session.snapshot().history
    shown = app.preview_layer.shown
    edit = app.edit_layer
    edit.drag(GOAL, None, None, "start")
    for k in range(5):
        edit.drag(GOAL, (1.4, 0.05 * k, 0.28), (1, 0, 0, 0), "update")
    assert _until(lambda: app.preview_layer.shown is not shown, 60)
    assert _until(lambda: app.preview_layer.shown.points[-1][1] > 0.15, 60)
    assert "drag_preview/path" in app.preview_layer.handles
    assert app.session.state.version == v0 and app.session.snapshot().history == history
    assert app.path_layer.drawn_version == v0  # the committed plan stays on show
    monkeypatch.setattr(_edit_layer, "REST_S", 0.2)  # the hand rests here: committed
    edit.drag(GOAL, (1.4, 0.25, 0.28), (1, 0, 0, 0), "update")
    assert _until(lambda: app.session.state.version == v0 + 1, 60)
    assert app.session.state.goal.position[1] == pytest.approx(0.25)
    assert GOAL in edit.dragging
    edit.drag(GOAL, (1.4, 0.25, 0.28), (1, 0, 0, 0), "end")  # let go where it rested
    _settle(app)
    assert app.session.state.version == v0 + 1
    assert app.path_layer.drawn_version == v0 + 1
    assert app.preview_layer.shown is None and not app.preview_layer.handles


def test_with_learn_on_edit_a_drag_end_learns(app):
    app.session.learn_on_edit = 3  # as `hyperguider serve` sets it (10)
    try:
        runs = []
        unsubscribe = app.session.subscribe(
            lambda ev: runs.append(ev) if type(ev).__name__ == "LearningFinished" else None
        )
        app.edit_layer.drag(GOAL, (1.4, -0.15, 0.28), (1, 0, 0, 0), "end")
        _settle(app)
        unsubscribe()
        assert len(runs) == 1 and runs[0].version == app.session.state.version
        assert [it.index for it in app.session.snapshot().history][0] == 1
    finally:
        app.session.learn_on_edit = 0


def _until(cond, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


@pytest.mark.parametrize(
    "position, wxyz",
    [
        ((math.nan, 0.0, 0.28), (1, 0, 0, 0)),
        ((1.0, 0.0, 0.28), (math.inf, 0, 0, 0)),
        ("junk", None),
    ],
)
def test_garbage_pose_from_a_client_is_rejected_and_the_app_keeps_working(app, position, wxyz):
    goal = app.session.state.goal
    app.edit_layer.drag(GOAL, position, wxyz, "end")
    _settle(app)
    assert app.session.state.goal == goal
    assert "⚠ goal:" in app.controls.status.content and "must be" in app.controls.status.content
    # The operator's gizmo is put back where the session has the goal.
    assert np.allclose(app.edit_layer.gizmos[GOAL].position, goal.position)
    app.edit_layer.drag(GOAL, (1.4, 0.1, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.session.state.goal.position[1] == pytest.approx(0.1)
    assert "⚠" not in app.controls.status.content


def test_pose_inside_geometry_is_reported_not_raised(app):
    goal = app.session.state.goal
    app.edit_layer.drag(GOAL, (0.5, 0.55, 0.05), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.session.state.goal == goal
    assert "inside" in app.controls.status.content


def test_add_resize_turn_delete_box(app):
    n = len(app.session.state.obstacles)
    oid = app.add_box(size=(0.2, 0.2, 0.2))
    _settle(app)
    box = app.session.state.obstacle(oid)
    assert len(app.session.state.obstacles) == n + 1
    assert box.center[2] == pytest.approx(0.1, abs=0.01)  # resting on the ground
    assert oid in app.edit_layer.boxes and GizmoKey.obstacle(oid) in app.edit_layer.gizmos
    assert any(o.startswith(f"#{oid} ") for o in app.controls.box_pick.options)
    app.resize_obstacle(oid, (0.3, 0.1, 0.2))
    app.turn_obstacle(oid, 0.5)
    _settle(app)
    box = app.session.state.obstacle(oid)
    assert box.size == (0.3, 0.1, 0.2) and box.yaw == pytest.approx(0.5)
    assert tuple(app.edit_layer.boxes[oid].dimensions) == pytest.approx((0.3, 0.1, 0.2))
    with pytest.raises(SessionError):
        app.resize_obstacle(oid, (math.nan, 1, 1))
    # What a GUI callback does with the same garbage: reported, never raised.
    event = SimpleNamespace(client=None, target=None)
    app.guard("resize box", lambda e: app.resize_obstacle(oid, (math.nan, 1, 1)))(event)
    app.edit_layer.drag(GizmoKey.obstacle(oid), (0.9, -0.4, 0.1), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.session.state.obstacle(oid).center[:2] == pytest.approx((0.9, -0.4))
    app.remove_obstacle(oid)
    _settle(app)
    assert oid not in app.edit_layer.boxes
    assert len(app.session.state.obstacles) == n


def test_waypoint_add_drag_remove(app):
    wid = app.add_waypoint()
    _settle(app)
    assert GizmoKey.waypoint(wid) in app.edit_layer.gizmos
    app.edit_layer.drag(GizmoKey.waypoint(wid), (0.5, -0.3, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.session.state.waypoint(wid).position[:2] == pytest.approx((0.5, -0.3))
    d = np.linalg.norm(app.path_layer.global_points[:, :2] - [0.5, -0.3], axis=1)
    assert d.min() < 0.06  # the drawn path passes the waypoint
    app.remove_waypoint(wid)
    _settle(app)
    assert GizmoKey.waypoint(wid) not in app.edit_layer.gizmos


def test_undo_redo_and_stale_results_are_never_drawn(app):
    goal = app.session.state.goal
    app.edit_layer.drag(GOAL, (1.3, 0.2, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.undo()
    _settle(app)
    assert app.session.state.goal == goal
    assert app.path_layer.drawn_version == app.session.state.version
    drawn = app.path_layer.drawn_version
    snap = app.session.snapshot()
    stale = SimpleNamespace(
        state=SimpleNamespace(version=snap.state.version + 1), result=snap.result
    )
    app.painter.drawn_result = None
    app.painter.draw_result(stale)
    assert app.path_layer.drawn_version == drawn
    assert app.redo()
    _settle(app)


def test_learn_fills_plots_and_layers_toggle(app):
    app.learn(2)
    _settle(app)
    assert app.controls.plots.rows >= 1
    assert len(app.controls.plots.handles[0].data[0]) == app.controls.plots.rows
    app.set_layer("voxels", True)
    app.set_layer("standable", True)
    _settle(app)
    assert app.map_layer.counts["voxels"] > 0 and app.map_layer.counts["standable"] > 0
    assert app.map_layer.handles["voxels"].visible
    app.set_layer("voxels", False)
    assert not app.map_layer.handles["voxels"].visible
    app.reset_weights()
    _settle(app)
    with pytest.raises(SessionError):
        app.set_layer("nonsense", True)


def test_robot_player_scrubs_and_plays(app):
    n = len(app.session.snapshot().result.states)
    app.controls.frame.value = 0
    assert app.robot_layer.frame == 0
    p0 = app.robot_layer.root.position.copy()
    app.controls.frame.value = n - 1
    assert app.robot_layer.frame == n - 1
    assert not np.allclose(app.robot_layer.root.position, p0)
    assert app.toggle_play()
    time.sleep(0.5)
    assert not app.toggle_play()
    assert app.controls.frame.value == app.robot_layer.frame


def test_save_load_and_exports(app):
    app.edit_layer.drag(GOAL, (1.4, -0.1, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    saved_goal = app.session.state.goal
    folder = app.save("roundtrip")
    assert folder.name == "roundtrip.hgsession" and folder.is_file()
    assert "roundtrip.hgsession" in app.saved_sessions()
    app.edit_layer.drag(GOAL, (1.4, 0.2, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    app.load(folder)
    _settle(app)
    assert app.session.state.goal == saved_goal
    with pytest.raises(SessionError):
        app.load("/etc")  # only the export folder
    doc = json.loads(app.export_path().read_text())
    assert len(doc["states"]) == len(app.session.snapshot().result.states)
    assert np.asarray(doc["states"][0]["joints"]).shape == (4, 3)
    assert app.export_path(suffix=".mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert "<html" in app.export_html().read_text().lower()
    # The button's client gets a direct download of the very file left in the export folder.
    sent = []
    client = SimpleNamespace(send_file_download=lambda *a, **kw: sent.append((a, kw)))
    path = app.export_path(client)
    assert path.parent == app.export_dir and path.is_file()
    ((args, kwargs),) = sent
    assert args == (path.name, path.read_bytes()) and kwargs == {"save_immediately": True}


def test_switch_scene_swaps_the_session(app):
    old = app.session
    app.switch(scene=tiny_scene("tiny2", goal_y=0.3), wait=True)
    assert app.session is not old and app.session.scene.name == "tiny2"
    assert app.wait_drawn(300)
    assert app.path_layer.drawn_version == app.session.state.version
    with pytest.raises(SessionError):
        old.plan()  # closed


def test_large_voxel_maps_are_drawn_as_a_point_cloud(app, monkeypatch):
    import viser

    from hyperguider.app import _map_layer

    layer = app.map_layer
    world, scene = app.session.model, app.session.scene
    layer.draw_voxels(world, scene)
    assert isinstance(layer.handles["voxels"], viser.BatchedMeshHandle)
    # Past MAX_BOXES voxels the layer switches to one sprite per voxel, same count and colours.
    monkeypatch.setattr(_map_layer, "MAX_BOXES", 10)
    layer.draw_voxels(world, scene)
    cloud = layer.handles["voxels"]
    assert isinstance(cloud, viser.PointCloudHandle)
    assert len(cloud.points) == layer.counts["voxels"] > 10
    assert cloud.points.dtype == np.float32
    monkeypatch.undo()
    layer.draw_voxels(world, scene)
    assert isinstance(layer.handles["voxels"], viser.BatchedMeshHandle)


def test_edits_and_draws_concurrently_read_only_the_published_map(app):
    """The planner thread changes the world's standable cells in place; the draw thread only
    ever reads the copy a snapshot publishes."""
    from hyperguider.app._redraw import Redraw
    from hyperguider.app._status import status_text

    app.set_layer("standable", True)
    _settle(app)
    session = app.session
    before = session.snapshot().standable
    kept = before.cells.copy()
    assert not before.cells.flags.writeable
    assert not np.shares_memory(before.cells, session.world.standable)
    errors: list[BaseException] = []
    stop = time.monotonic() + 3.0

    def draw_loop():
        try:
            while time.monotonic() < stop:
                app.painter.draw(Redraw.STANDABLE | Redraw.STATUS)
                status_text(session.snapshot())
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    drawer = threading.Thread(target=draw_loop)
    drawer.start()
    oid = session.add_obstacle((0.0, 0.0, 0.15), (0.3, 0.3, 0.3))
    for k in range(20):
        session.move_obstacle(oid, (-0.3 + 0.03 * k, 0.0, 0.15))
    drawer.join()
    _settle(app)
    assert errors == []
    after = session.snapshot().standable
    assert after.world_version > before.world_version
    assert np.array_equal(before.cells, kept)  # a published map never changes
    assert np.array_equal(after.cells, session.world.standable)
    assert not np.array_equal(after.cells, kept)  # the box did change the map
    session.remove_obstacle(oid)
    app.set_layer("standable", False)
    _settle(app)


def test_status_text_is_a_pure_function_of_the_snapshot(app):
    from dataclasses import replace

    from hyperguider.app._status import status_text
    from hyperguider.session import JobKind, Progress

    snap = app.session.snapshot()
    idle = status_text(snap)
    assert idle.text == "**idle**" and not idle.busy and idle.summary.startswith("iteration")
    busy = replace(
        snap,
        status="learning",
        detail="iteration 2",
        progress=Progress(snap.state.version, JobKind.LEARN, 2, 4, target=5, cells=10),
    )
    view = status_text(busy, edit_error="goal: bad")
    assert view.busy and view.progress == pytest.approx(100 * 1.5 / 4)
    assert "learning" in view.text and "goal: bad" in view.text
    stale = replace(busy, progress=replace(busy.progress, version=snap.state.version - 1))
    assert status_text(stale).progress == 0.0
    assert "loading" in status_text(snap, switching=True).text


def test_a_dragged_cut_slider_redraws_the_newest_value_only(monkeypatch):
    """Slider steps that arrive while a (slow) cut is drawn are coalesced: a burst of steps is
    two redraws, and the cut ends at the last value."""
    import viser
    from _app_scenes import indoor_scene

    from hyperguider.app._scene_layer import SceneLayer

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        layer = SceneLayer(server)
        layer.draw(indoor_scene(cut_above=None))
        drawn, started, release = [], threading.Event(), threading.Event()
        redraw = layer._redraw

        def held_redraw():  # a redraw that lasts until the test lets it go on
            drawn.append(layer.cut_above)
            started.set()
            assert release.wait(30)
            redraw()

        monkeypatch.setattr(layer, "_redraw", held_redraw)
        first = threading.Thread(target=layer.slide_cut, args=(1.0,))
        first.start()
        assert started.wait(10)
        # Each later value returns without waiting for the redraw under way: all five are
        # done while that redraw is still held.
        later = threading.Thread(
            target=lambda: [layer.slide_cut(v) for v in (1.1, 1.2, 1.3, 1.4, 1.5)]
        )
        later.start()
        later.join(10)
        assert not later.is_alive() and drawn == [1.0]
        release.set()
        first.join(10)
        assert drawn == [1.0, 1.5] and layer.cut_above == 1.5
        layer.slide_cut(float("nan"))  # garbage from a client changes nothing
        assert layer.cut_above == 1.5 and drawn == [1.0, 1.5]
    finally:
        server.stop()
