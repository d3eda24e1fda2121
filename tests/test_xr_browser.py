"""The WebXR client in headless Chromium with Meta's iwer emulating a Quest 3: enter
immersive-vr and drive every controller action through the emulated controllers, against one
OperatorApp + XR bridge (as `hyperguider serve` runs them). The tests share one server, one
browser and one headset page and run in file order, each starting from what the last left."""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from _app_scenes import tiny_scene
from _xr_page import aim, button, frames, open_xr, point_and_click, set_controller, wait_js

from hyperguider.app import OperatorApp, free_port
from hyperguider.session import LearningFinished, PreviewReady, Session
from hyperguider.xr import XRBridge

pytestmark = pytest.mark.browser

HEAD = np.array([0.0, 1.6, 0.0])


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    a = OperatorApp(
        session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path_factory.mktemp("ex")
    )
    a.set_layer("robot", False)  # the desktop page's robot is slow in software WebGL
    oid = a.session.add_obstacle([0.5, 0.0, 0.16], [0.3, 0.3, 0.3])
    a.obstacle_id = oid
    assert a.wait_drawn(60)
    yield a
    a.close()


@pytest.fixture(scope="module")
def bridge(app):
    b = XRBridge(lambda: app.session, port=free_port())
    yield b
    b.close()


@pytest.fixture(scope="module")
def page(browser, bridge, app):
    p = open_xr(browser, bridge.url, width=480, height=360)
    wait_js(p, f"__hgxr.resultVersion === {app.session.state.version}", timeout=120)
    yield p
    p.close()


def _xr(page, p) -> np.ndarray:
    return np.array(page.evaluate("(p) => __hgxr.toXR(p)", [float(v) for v in p]))


def _synced(page, app, timeout=60.0) -> None:
    """The headset shows the session's current edit state and its finished result."""
    assert app.session.wait(timeout)
    v = app.session.state.version
    wait_js(page, f"__hgxr.version === {v} && __hgxr.resultVersion === {v}", timeout=timeout)


def _press(page, key: str, hand: str = "left") -> None:
    """Point `hand` at a panel button and pull the trigger."""
    target = page.evaluate("(k) => __hgxr.panelButtonXR(k)", key)
    point_and_click(page, hand, np.asarray(target) + [0.25, -0.15, 0.35], target)


def _until(pred, timeout=60.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


def _global_cells(app) -> np.ndarray:
    return np.asarray(app.session.snapshot().result.global_plan.cells)


def test_enter_vr_grab_an_obstacle_and_move_it(page, app):
    assert page.evaluate("() => document.getElementById('enter-vr').textContent") == "Enter VR"
    page.click("#enter-vr")
    wait_js(page, "__hgxr.presenting", timeout=30)
    frames(page, 3)
    assert page.evaluate("() => __hgxr.view.mode") == "table"
    _synced(page, app)
    oid = app.obstacle_id
    before = _global_cells(app).copy()
    center = np.array(app.session.state.obstacle(oid).center)
    inside, moved_to = _xr(page, center), _xr(page, center + [0.0, 0.3, 0.0])
    set_controller(page, "right", inside)
    frames(page, 2)
    v0 = app.session.state.version
    previews: list = []
    unsubscribe = app.session.subscribe(
        lambda ev: previews.append(ev) if isinstance(ev, PreviewReady) else None
    )
    button(page, "right", "trigger", 1.0)
    frames(page, 2)
    for k in range(1, 6):
        set_controller(page, "right", inside + (moved_to - inside) * k / 5)
        frames(page, 1)
    frames(page, 2)
    # While held, the box's global path is previewed (no edit, no learning) ...
    for _ in range(50):
        if previews:
            break
        frames(page, 1)
        time.sleep(0.1)
    unsubscribe()
    assert page.evaluate("() => __hgxr.previews") >= 1 and previews and previews[-1].ok
    assert app.session.state.version == v0
    # ... and letting go commits the move.
    button(page, "right", "trigger", 0.0)
    frames(page, 2)
    wait_js(page, f"__hgxr.state.obstacles[0].center[1] > {center[1] + 0.25}", timeout=30)
    assert app.session.state.version == v0 + 1
    new = np.array(app.session.state.obstacle(oid).center)
    np.testing.assert_allclose(new, center + [0.0, 0.3, 0.0], atol=0.01)
    _synced(page, app)
    after = _global_cells(app)
    assert before.shape != after.shape or np.any(before != after), "the global path is unchanged"
    xr_path = np.array(page.evaluate("() => __hgxr.globalPath.points")).reshape(-1, 3)
    spec = app.session.world.spec
    np.testing.assert_allclose(xr_path, spec.index_to_world(after), atol=1e-5)


def test_the_xr_edit_shows_up_in_a_viser_client(browser, page, app):
    box = app.session.state.obstacle(app.obstacle_id)
    viser_page = browser.new_page(viewport={"width": 800, "height": 600})
    try:
        viser_page.goto(app.url)
        text = re.compile(rf"box #{app.obstacle_id}: .* at \(0\.50, {box.center[1]:.2f}")
        viser_page.get_by_text(text).first.wait_for(state="attached", timeout=60_000)
    finally:
        viser_page.close()


def test_a_desktop_edit_reaches_the_headset(page, app):
    oid = app.add_box([1.0, -0.5, 0.11], (0.2, 0.2, 0.2))
    wait_js(page, f"__hgxr.state.obstacles.some((o) => o.id === {oid})", timeout=30)
    state = page.evaluate("() => __hgxr.state")
    assert state["version"] == app.session.state.version
    got = next(o for o in state["obstacles"] if o["id"] == oid)
    np.testing.assert_allclose(got["center"], [1.0, -0.5, 0.11])
    app.session.remove_obstacle(oid)
    wait_js(page, f"!__hgxr.state.obstacles.some((o) => o.id === {oid})", timeout=30)
    _synced(page, app)


def test_stick_and_two_hand_stretch_resize_and_a_button_deletes(page, app):
    oid = app.obstacle_id
    box = app.session.state.obstacle(oid)
    inside = _xr(page, box.center)
    set_controller(page, "right", inside)
    frames(page, 2)
    button(page, "right", "trigger", 1.0)
    frames(page, 2)
    page.evaluate("() => __iwer.controllers.right.updateAxes('thumbstick', 0, -1)")
    frames(page, 20)
    page.evaluate("() => __iwer.controllers.right.updateAxes('thumbstick', 0, 0)")
    frames(page, 2)
    button(page, "right", "trigger", 0.0)
    frames(page, 2)
    wait_js(page, f"__hgxr.state.obstacles[0].size[0] > {box.size[0] * 1.05}", timeout=30)
    grown = app.session.state.obstacle(oid).size
    assert grown[0] > box.size[0] * 1.05

    # Both hands on the box, then pull them apart: the box scales with their distance.
    set_controller(page, "right", inside + [0.01, 0, 0])
    set_controller(page, "left", inside - [0.01, 0, 0])
    frames(page, 2)
    button(page, "right", "trigger", 1.0)
    frames(page, 2)
    button(page, "left", "trigger", 1.0)
    frames(page, 2)
    set_controller(page, "left", inside - [0.03, 0, 0])
    frames(page, 3)
    button(page, "left", "trigger", 0.0)
    frames(page, 1)
    button(page, "right", "trigger", 0.0)
    frames(page, 2)
    wait_js(page, f"__hgxr.state.obstacles[0].size[0] > {grown[0] * 1.5}", timeout=30)
    np.testing.assert_allclose(app.session.state.obstacle(oid).size, np.array(grown) * 2, rtol=0.1)

    n = len(app.session.state.obstacles)
    set_controller(page, "right", inside)
    frames(page, 2)
    button(page, "right", "trigger", 1.0)
    frames(page, 2)
    button(page, "right", "a-button", 1.0)
    frames(page, 2)
    button(page, "right", "a-button", 0.0)
    button(page, "right", "trigger", 0.0)
    frames(page, 2)
    wait_js(page, f"__hgxr.state.obstacles.length === {n - 1}", timeout=30)
    assert all(k != oid for k, _ in app.session.state.obstacles)
    _synced(page, app)


def test_trigger_on_a_surface_creates_a_box_there(page, app):
    _press(page, "tool-box")
    assert page.evaluate("() => __hgxr.app.tool") == "box"
    n = len(app.session.state.obstacles)
    ground = _xr(page, [0.3, -0.4, 0.0])
    point_and_click(page, "right", ground + [0.0, 0.3, 0.2], ground)
    wait_js(page, f"__hgxr.state.obstacles.length === {n + 1}", timeout=30)
    _, box = app.session.state.obstacles[-1]
    assert np.linalg.norm(np.array(box.center[:2]) - [0.3, -0.4]) < 0.03
    assert box.center[2] - box.size[2] / 2 == pytest.approx(0.0, abs=0.01)  # on the ground
    _synced(page, app)


def test_point_and_click_sets_the_goal_with_the_controllers_heading(page, app):
    _press(page, "tool-goal")
    target = np.array([1.3, 0.3, 0.0])
    ground = _xr(page, target)
    # Point from the scene's -x side, so the heading is about +x (yaw ≈ 0), a bit to +y.
    origin = _xr(page, target + [-0.8, -0.2, 0.0]) + [0.0, 0.35, 0.0]
    point_and_click(page, "right", origin, ground)
    wait_js(page, f"Math.abs(__hgxr.state.goal.position[1] - {target[1]}) < 0.03", timeout=30)
    goal = app.session.state.goal
    assert np.linalg.norm(np.array(goal.position[:2]) - target[:2]) < 0.03
    assert goal.position[2] == pytest.approx(app.session.robot.standing_height, abs=0.01)
    assert goal.yaw == pytest.approx(math.atan2(0.2, 0.8), abs=0.05)
    _synced(page, app)
    end = app.session.world.spec.index_to_world(_global_cells(app)[-1:])[0]
    assert np.linalg.norm(end[:2] - target[:2]) < 0.1


def test_start_by_pointing_in_the_walk_in_view_and_teleport(page, app):
    _press(page, "view")
    view = page.evaluate("() => __hgxr.view")
    assert view["mode"] == "walk" and view["scale"] == 1
    # 1:1: a scene metre is an XR metre, and the operator stands at the start.
    start = np.array(app.session.state.start.position)
    feet = _xr(page, start - [0, 0, app.session.robot.standing_height])
    assert np.linalg.norm(feet[[0, 2]]) < 0.01 and abs(feet[1]) < 0.01
    step = _xr(page, start + [1.0, 0.0, 0.0]) - _xr(page, start)
    assert np.linalg.norm(step) == pytest.approx(1.0, abs=1e-6)

    _press(page, "tool-start")
    target = np.array([-0.2, 0.3, 0.0])
    ground = _xr(page, target)
    origin = _xr(page, target + [0.0, -0.6, 0.0]) + [0.0, 1.0, 0.0]
    point_and_click(page, "right", origin, ground)
    wait_js(page, f"Math.abs(__hgxr.state.start.position[1] - {target[1]}) < 0.03", timeout=30)
    s = app.session.state.start
    assert np.linalg.norm(np.array(s.position[:2]) - target[:2]) < 0.03
    assert s.yaw == pytest.approx(math.pi / 2, abs=0.05)  # pointed along the scene's +y
    _synced(page, app)

    _press(page, "tool-teleport")
    target = np.array([1.0, -0.3, 0.0])
    ground = _xr(page, target)
    point_and_click(page, "right", HEAD + [0.2, -0.3, -0.2], ground)
    head = np.array(
        page.evaluate("() => [__iwer.position.x, __iwer.position.y, __iwer.position.z]")
    )
    now = _xr(page, target)
    assert np.linalg.norm(now[[0, 2]] - head[[0, 2]]) < 0.01 and abs(now[1]) < 0.01


def test_waypoints_are_added_and_dragged(page, app):
    _press(page, "tool-waypoint")
    target = np.array([0.9, 0.35, 0.0])
    ground = _xr(page, target)
    point_and_click(page, "right", HEAD + [0.3, -0.5, -0.1], ground)
    wait_js(page, "__hgxr.state.waypoints.length === 1", timeout=30)
    wid, wp = app.session.state.waypoints[0]
    assert np.linalg.norm(np.array(wp.position[:2]) - target[:2]) < 0.03
    _synced(page, app)
    # Aim at the waypoint's sphere, hold the trigger, carry it 0.2 m along -y, let go.
    sphere = _xr(page, wp.position)
    origin = sphere + [0.0, 0.4, 0.4]
    set_controller(page, "right", origin, aim(origin, sphere))
    frames(page, 2)
    button(page, "right", "trigger", 1.0)
    frames(page, 2)
    shift = _xr(page, np.array(wp.position) + [0, -0.2, 0]) - sphere
    set_controller(page, "right", origin + shift, aim(origin, sphere))
    frames(page, 3)
    button(page, "right", "trigger", 0.0)
    frames(page, 2)
    wait_js(page, f"__hgxr.state.waypoints[0].position[1] < {wp.position[1] - 0.15}", timeout=30)
    moved = app.session.state.waypoint(wid).position
    np.testing.assert_allclose(moved, np.array(wp.position) + [0, -0.2, 0], atol=0.01)
    _synced(page, app)


def test_panel_buttons_undo_redo_iterate_learn(page, app):
    st = app.session.state
    _press(page, "undo")
    wait_js(page, f"__hgxr.version === {st.version + 1}", timeout=30)
    ((_, wp),) = app.session.state.waypoints
    assert wp.position[1] > 0.3  # the drag along -y is undone
    _press(page, "redo")
    wait_js(page, f"__hgxr.version === {st.version + 2}", timeout=30)
    assert app.session.state == st
    _synced(page, app)
    runs: list = []
    unsubscribe = app.session.subscribe(
        lambda ev: runs.append(ev) if isinstance(ev, LearningFinished) else None
    )
    try:
        _press(page, "iterate")
        assert _until(lambda: len(runs) == 1)
        assert len(runs[0].iterations) == 1
        _press(page, "learn")
        assert _until(lambda: len(runs) == 2, 120)
    finally:
        unsubscribe()
    _synced(page, app)
    last = app.session.snapshot().history[-1]
    wait_js(page, f"__hgxr.status.row && __hgxr.status.row.index === {last.index}", 30)
    row = page.evaluate("() => __hgxr.status.row")
    assert row["states"] == last.path_states and row["requests"] == last.requests


def test_grips_move_and_scale_the_table_top(page, app, tmp_path):
    _press(page, "view")
    assert page.evaluate("() => __hgxr.view.mode") == "table"
    v0 = page.evaluate("() => __hgxr.view")
    left, right = HEAD + [-0.2, -0.5, -0.4], HEAD + [0.2, -0.5, -0.4]
    set_controller(page, "left", left)
    set_controller(page, "right", right)
    frames(page, 2)
    button(page, "left", "squeeze", 1.0)
    button(page, "right", "squeeze", 1.0)
    frames(page, 2)
    set_controller(page, "left", left - [0.2, 0, 0])
    set_controller(page, "right", right + [0.2, 0, 0])
    frames(page, 3)
    button(page, "left", "squeeze", 0.0)
    button(page, "right", "squeeze", 0.0)
    frames(page, 2)
    v1 = page.evaluate("() => __hgxr.view")
    assert v1["scale"] == pytest.approx(2 * v0["scale"], rel=0.05)
    # One grip drags the table.
    button(page, "right", "squeeze", 1.0)
    frames(page, 2)
    set_controller(page, "right", right + [0.2, 0.1, 0])
    frames(page, 3)
    button(page, "right", "squeeze", 0.0)
    frames(page, 2)
    v2 = page.evaluate("() => __hgxr.view")
    np.testing.assert_allclose(np.subtract(v2["position"], v1["position"]), [0, 0.1, 0], atol=0.01)

    # The XR view's screenshot (the emulated headset's canvas) shows the scene, not background.
    page.evaluate("() => __iwer.quaternion.set(-0.38, 0, 0, 0.92)")  # look down at the table
    frames(page, 3)
    shot = tmp_path / "xr.png"
    page.screenshot(path=str(shot))
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    background = np.array([0x1D, 0x22, 0x30])
    assert np.mean(np.abs(img - background).sum(axis=2) > 40) > 0.1


def test_a_hand_tracking_pinch_works_like_the_trigger(page, app):
    _press(page, "tool-goal")
    page.evaluate("() => { __iwer.quaternion.set(0, 0, 0, 1); __iwer.primaryInputMode = 'hand'; }")
    frames(page, 3)
    target = np.array([1.2, -0.3, 0.0])
    ground = _xr(page, target)
    origin = _xr(page, target + [-0.5, 0.0, 0.0]) + [0.0, 0.3, 0.0]
    page.evaluate(
        "([p, q]) => { const h = __iwer.hands.right; h.position.set(...p);"
        " h.quaternion.set(...q); }",
        [origin.tolist(), aim(origin, ground)],
    )
    frames(page, 3)
    page.evaluate("() => __iwer.hands.right.updatePinchValue(1)")
    frames(page, 3)
    page.evaluate("() => __iwer.hands.right.updatePinchValue(0)")
    frames(page, 3)
    wait_js(page, f"Math.abs(__hgxr.state.goal.position[1] - ({target[1]})) < 0.03", timeout=30)
    goal = app.session.state.goal
    assert np.linalg.norm(np.array(goal.position[:2]) - target[:2]) < 0.03
    assert goal.yaw == pytest.approx(0.0, abs=0.05)
    page.evaluate("() => { __iwer.primaryInputMode = 'controller'; }")
    frames(page, 2)
