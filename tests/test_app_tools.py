"""The app's viser tools without a browser: click-to-place (the click's ray cast on the scene),
the hotkey commands, the upload button's checks and loaders, the floating plots panel."""

from __future__ import annotations

import io
import time
import zipfile
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from _app_scenes import tiny_scene
from viser import _messages

from hyperguider.app import OperatorApp, _upload, free_port
from hyperguider.app._gizmo_key import GOAL
from hyperguider.errors import HyperGuiderError, SessionError
from hyperguider.session import Session

DOWN = (0.0, 0.0, -1.0)


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    a = OperatorApp(
        session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path_factory.mktemp("ex")
    )
    assert a.wait_drawn(300)
    yield a
    a.close()


def _settle(app) -> None:
    assert app.edit_layer.pump.flush(10)
    assert app.wait_drawn(300)


def _listening(app) -> bool:
    tools = app.controls.click
    return any(e.callback == tools._clicked for e in app.server.scene._scene_pointer_cb)


def _click(app, origin, direction=DOWN) -> None:
    """What viser's click callback is handed (its pool thread), minus the client."""
    event = SimpleNamespace(ray_origin=origin, ray_direction=direction, client=None)
    app.controls.click._clicked(event)


def test_a_click_places_the_goal_start_waypoint_and_box_on_the_surface(app):
    tools = app.controls.click
    assert tools.tool == "none" and not _listening(app)
    tools.choose("goal")
    assert _listening(app) and app.controls.click.pick.value == "goal"
    v0, goal0 = app.session.state.version, app.session.state.goal
    _click(app, (1.2, 0.2, 3.0))
    _settle(app)
    goal = app.session.state.goal
    assert goal.position[:2] == pytest.approx((1.2, 0.2), abs=1e-6)
    assert goal.position[2] == pytest.approx(app.session.robot.standing_height, abs=1e-6)
    assert goal.yaw == goal0.yaw  # a click moves the goal, its heading stays
    assert app.session.state.version == v0 + 1
    assert np.linalg.norm(app.path_layer.global_points[-1][:2] - [1.2, 0.2]) < 0.1
    # On the step (0.1 m high) the pose stands on its top, not the ground's height.
    tools.choose("start")
    _click(app, (0.5, 0.55, 3.0))
    _settle(app)
    assert app.session.state.start.position[2] == pytest.approx(
        0.1 + app.session.robot.standing_height, abs=1e-6
    )
    tools.choose("waypoint")
    n = len(app.session.state.waypoints)
    _click(app, (0.6, -0.3, 2.0), (0.0, 0.0, -2.0))  # any length of direction
    _settle(app)
    (wid, wp) = app.session.state.waypoints[-1]
    assert len(app.session.state.waypoints) == n + 1
    assert wp.position[:2] == pytest.approx((0.6, -0.3))
    tools.choose("box")
    boxes = len(app.session.state.obstacles)
    _click(app, (0.0, -0.5, 3.0))
    _settle(app)
    oid, box = app.session.state.obstacles[-1]
    assert len(app.session.state.obstacles) == boxes + 1
    assert box.center[:2] == pytest.approx((0.0, -0.5)) and box.center[2] == pytest.approx(
        0.15, abs=0.01
    )  # resting on the ground
    # Each placement is one ordinary edit: undo takes them back one at a time.
    assert app.undo() and app.undo()
    _settle(app)
    assert len(app.session.state.obstacles) == boxes and len(app.session.state.waypoints) == n
    assert app.undo() and app.undo()
    _settle(app)
    assert app.session.state.goal == goal0
    tools.choose("none")
    assert not _listening(app)
    assert tools.placed == 4


@pytest.mark.parametrize(
    "origin, direction, why",
    [
        ((0.0, 0.0, 3.0), (0.0, 0.0, 1.0), "hit no scene geometry"),  # into the sky
        ((5.0, 5.0, 3.0), DOWN, "hit no scene geometry"),  # beside the scene
        ((float("nan"), 0.0, 3.0), DOWN, "finite"),  # garbage from a client
        ((0.0, 0.0, 3.0), (0.0, 0.0, 0.0), "hit no scene geometry"),
    ],
)
def test_a_click_on_nothing_is_a_one_line_notice_and_changes_nothing(app, origin, direction, why):
    app.controls.click.choose("goal")
    try:
        v0 = app.session.state.version
        _click(app, origin, direction)
        _settle(app)
        assert app.session.state.version == v0
        status = app.controls.status.content
        assert "⚠ place goal:" in status and why in status
        assert "\n" not in app.notes()[0]
    finally:
        app.controls.click.choose("none")


def test_a_click_where_the_robot_cannot_stand_is_refused(app):
    oid = app.session.add_obstacle((0.0, -0.4, 0.3), (0.6, 0.6, 0.6))
    _settle(app)
    try:
        v0, goal = app.session.state.version, app.session.state.goal
        # The virtual box is not scene geometry: the ray meets the ground under it, where the
        # robot's trunk would be inside the box.
        with pytest.raises(HyperGuiderError, match="not a place the robot can stand"):
            app.controls.click.place((0.0, -0.4, 3.0), DOWN, "goal")
        assert app.session.state.version == v0 and app.session.state.goal == goal
        with pytest.raises(SessionError, match="no click tool"):
            app.controls.click.place((1.0, 0.0, 3.0), DOWN, "none")
        with pytest.raises(SessionError, match="unknown click tool"):
            app.controls.click.choose("teleport")
    finally:
        app.session.remove_obstacle(oid)
        _settle(app)


def test_the_app_is_every_host_its_panel_parts_are_typed_against(app):
    from hyperguider.app import _hosts

    for host in (_hosts.ClickHost, _hosts.HotkeyHost, _hosts.UploadHost, _hosts.PanelHost):
        assert isinstance(app, host), host.__name__
    assert app.controls.click.host is app and app.controls.hotkeys.host is app


def test_hotkeys_are_palette_commands_wired_to_the_actions(app):
    from hyperguider.app._hotkeys import HOTKEYS

    commands = app.server.gui._command_handle_from_uuid
    bound = {(c.hotkey, c.modifier): c for c in commands.values()}
    assert ("Z", "cmd/ctrl") in bound and ("Z", "cmd/ctrl+shift") in bound
    assert ("L", None) in bound and ("C", None) in bound
    assert len(bound) == len(HOTKEYS)  # no two commands share a key
    # No hotkey takes a key viser's camera uses.
    assert not {k for k, _ in bound} & set("WASDQE")

    def press(key, modifier=None):
        for cb in bound[(key, modifier)]._impl.trigger_cb:
            cb(SimpleNamespace(client=None))

    goal = app.session.state.goal
    app.edit_layer.drag(GOAL, (1.3, -0.2, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    press("Z", "cmd/ctrl")
    _settle(app)
    assert app.session.state.goal == goal
    press("Z", "cmd/ctrl+shift")
    _settle(app)
    assert app.session.state.goal.position[1] == pytest.approx(-0.2)
    runs = []
    unsubscribe = app.session.subscribe(
        lambda ev: runs.append(ev) if type(ev).__name__ == "LearningFinished" else None
    )
    press("L")
    _settle(app)
    unsubscribe()
    assert len(runs) == 1 and runs[0].version == app.session.state.version
    press("1")
    assert app.controls.click.tool == "goal" and _listening(app)
    press("escape")
    assert app.controls.click.tool == "none" and not _listening(app)
    # The cutaway: on at half the scene's height (tiny has no cut_above), off, on again there.
    layer = app.scene_layer
    assert layer.cut_above is None
    press("C")
    assert _wait(lambda: layer.cut_above is not None)
    cut = layer.cut_above
    lo, top = app.controls.cut.min, app.controls.cut.max
    assert cut == pytest.approx(round((lo + top) / 2, 2))
    press("C")
    assert _wait(lambda: layer.cut_above is None)
    press("C")
    assert _wait(lambda: layer.cut_above == cut)
    press("C")
    assert _wait(lambda: layer.cut_above is None)


def _wait(pred, timeout=30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def test_the_plots_float_in_their_own_panel(app):
    panel = app.controls.side
    assert type(panel).__name__ == "PanelHandle"
    assert panel._impl.props._tab_labels == ("Learning plots", "Keys")
    assert "Ctrl+Z" in app.controls.keys_help.content
    # The plots live in that panel's first tab.
    tab_container = panel._impl.props._tab_container_ids[0]
    assert app.controls.plots.handles[0]._impl.parent_container_id == tab_container


# ---------------------------------------------------------------------- uploads
def _scene_toml(name: str, goal_y: float = 0.0, extra: str = "") -> str:
    return f"""
[scene]
name = "{name}"
voxel_size = 0.05
robot = "go1"
ground = {{ min = [-0.8, -0.8], max = [1.8, 0.8], terrain = "concrete" }}
start = {{ position = [-0.4, 0.0, 0.28] }}
goal = {{ position = [1.4, {goal_y}, 0.28] }}
{extra}"""


def _switched(app, old, name) -> None:
    assert _wait(lambda: app.session is not old, 300)
    assert app.session.scene.name == name
    assert app.wait_drawn(300)


def _uploads_left(app) -> list[str]:
    root = app.export_dir / "uploads"
    return sorted(p.name for p in root.iterdir()) if root.is_dir() else []


@pytest.mark.parametrize(
    "name, content, why",
    [
        ("bad.toml", b"[scene\nname = ", "not valid TOML"),
        ("nogoal.toml", b'[scene]\nname = "x"\n', "goal"),
        ("bad.zip", b"PK\x03\x04 not really", "not a zip"),
        ("bad.hgsession", b"{ nope", "bad.hgsession"),
        ("notes.docx", b"hello", "not a file the app opens"),
        ("", b"x", "needs a file name"),
    ],
)
def test_a_bad_upload_is_one_line_and_changes_nothing(app, name, content, why):
    before, kept = app.session, _uploads_left(app)
    v0 = before.state.version
    with pytest.raises(HyperGuiderError, match=why) as info:
        app.controls.uploads.accept(name, content)
    assert "\n" not in str(info.value)
    assert app.session is before and before.state.version == v0
    assert _uploads_left(app) == kept  # nothing of it stays on disk
    # Through the button's callback it is the usual notice instead of an exception.
    upload = SimpleNamespace(name=name, content=content)
    event = SimpleNamespace(client=None, target=SimpleNamespace(value=upload))
    app.controls.uploads.on_upload(event)
    error = app.notes()[0]
    assert error.startswith("upload: ") and why in error and "\n" not in error


def _zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in members.items():
            zf.writestr(k, v)
    return buf.getvalue()


def test_a_zip_that_escapes_its_folder_or_holds_no_single_scene_is_refused(app):
    kept = _uploads_left(app)
    toml = _scene_toml("z").encode()
    for members, why in (
        ({"../evil.toml": toml}, "outside the zip"),
        ({"a.toml": toml, "b.toml": toml}, "exactly one .toml"),
        ({"readme.txt": b"hi"}, "exactly one .toml"),
    ):
        with pytest.raises(SessionError, match=why):
            app.controls.uploads.accept("scene.zip", _zip(members))
    assert _uploads_left(app) == kept
    assert not (app.export_dir / "evil.toml").exists()


def test_oversized_or_lying_transfers_are_cut_off_before_they_are_buffered(app):
    ups = app.controls.uploads
    states = app.server.gui._current_file_upload_states
    uuid = ups.button._impl.uuid
    refused = ups.refused
    big = _messages.FileTransferStartUpload(
        uuid, "t-big", "huge.zip", "application/zip", 10, _upload.MAX_UPLOAD_BYTES + 1
    )
    ups._on_start(7, big)
    assert "t-big" not in states and ups.refused == refused + 1
    assert "limit" in app.notes()[0]
    # A transfer that declares 10 bytes and then sends more is dropped at that part.
    lie = _messages.FileTransferStartUpload(uuid, "t-lie", "a.toml", "text/plain", 2, 10)
    ups._on_start(7, lie)
    assert "t-lie" in states
    ups._on_part(7, _messages.FileTransferPart(uuid, "t-lie", 0, b"x" * 8))
    assert states["t-lie"]["transferred_bytes"] == 8
    ups._on_part(7, _messages.FileTransferPart(uuid, "t-lie", 1, b"x" * 1000))
    assert "t-lie" not in states and ups.refused == refused + 2
    assert "sent more than it declared" in app.notes()[0]


def test_uploading_a_scene_a_zip_with_its_mesh_a_scan_and_a_session(app):
    ups = app.controls.uploads
    # A scene TOML alone.
    old = app.session
    assert ups.accept("up1.toml", _scene_toml("up1", goal_y=0.2).encode()) == "scene up1"
    _switched(app, old, "up1")
    assert app.session.state.goal.position[1] == pytest.approx(0.2)
    # A zip: the scene and the mesh file it names, in a sub-folder.
    box = trimesh.creation.box((0.4, 0.4, 0.1))
    box.apply_translation((0.5, -0.4, 0.05))
    extra = '[[mesh]]\nname = "step"\nfile = "meshes/step.stl"\nterrain = "wood"\n'
    data = _zip(
        {
            "up2/scene.toml": _scene_toml("up2", extra=extra).encode(),
            "up2/meshes/step.stl": box.export(file_type="stl"),
        }
    )
    old = app.session
    ups.accept("up2.zip", data)
    _switched(app, old, "up2")
    assert [m.name for m in app.session.scene.meshes][-1] == "step"
    top = app.session.model.scene_hit((0.5, -0.4, 3.0), DOWN)
    assert top[2] == pytest.approx(0.1)
    # A scan alone opens as that scan's scene (start and goal over its middle: place them).
    g = np.mgrid[-1:1:0.02, -1:1:0.02].reshape(2, -1).T
    xyz = "\n".join(f"{x:.3f} {y:.3f} 0.0" for x, y in g).encode()
    old = app.session
    ups.accept("floor.xyz", xyz)
    _switched(app, old, "floor")
    app.controls.click.choose("goal")
    _click(app, (0.7, 0.3, 3.0))
    _settle(app)
    assert app.session.state.goal.position[:2] == pytest.approx((0.7, 0.3))
    app.controls.click.choose("none")
    # A session file: saved, changed, then uploaded: it is resumed.
    saved = app.save("to-upload")
    goal = app.session.state.goal
    app.edit_layer.drag(GOAL, (-0.5, -0.5, 0.28), (1, 0, 0, 0), "end")
    _settle(app)
    assert app.session.state.goal != goal
    assert ups.accept("mine.hgsession", saved.read_bytes()).startswith("session upload-mine")
    _settle(app)
    assert app.session.state.goal == goal
    # A session of another scene is refused (one line) and leaves no file behind.
    n = len(app.saved_sessions())
    app.switch(scene=tiny_scene(), wait=True)
    assert app.wait_drawn(300)
    with pytest.raises(SessionError):
        ups.accept("other.hgsession", saved.read_bytes())
    assert len(app.saved_sessions()) == n
