"""The operator's edits made in a real headless Chromium (Playwright, software WebGL):
dragging the goal's gizmo or a virtual box's replans, the GUI's Add box reaches the session,
and a second page sees the first page's edit.

The app runs the report look (no shadow maps, no environment map; see app/_render.py) with the
robot hidden: what is under test is the page's pointer, gizmo and GUI traffic to the session,
which the look does not touch, and software WebGL draws each frame of the app's own look about
ten times slower (docs/benchmarks.md, `hyperguider render`). test_browser.py keeps the app's
own look for what the operator sees."""

from __future__ import annotations

import numpy as np
import pytest
from _app_scenes import tiny_scene
from _browser_page import look, open_page, wait

from hyperguider.app import OperatorApp, free_port
from hyperguider.app._export import project, render_client
from hyperguider.app._gizmo_key import GOAL, GizmoKey
from hyperguider.session import Session

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    a = OperatorApp(
        session=Session(tiny_scene()),
        port=free_port(),
        export_dir=tmp_path_factory.mktemp("ex"),
        look="report",
    )
    assert a.wait_drawn(300)
    # The operator's own "robot" toggle: go1's meshes are tens of thousands of triangles, and
    # the robot stands on the goal, where the goal test grabs its gizmo.
    a.controls.toggles["robot"].value = False
    a.set_layer("robot", False)
    yield a
    a.close()


def _pull_gizmo_x(page, client, app, key: GizmoKey, center) -> None:
    """Grab gizmo `key`'s x arrow in the page and pull it about 0.25 m along +x, until the
    app holds the pulled pose; then release. Every wait is on the app's state (the drag
    began, the gizmo moved, the drag ended), never on time, so a loaded machine only makes
    it slower."""
    center = np.asarray(center, float)
    s = app.edit_layer.scale
    gizmo = app.edit_layer.gizmos[key]
    grabbed = False
    # Grab the gizmo's x arrow (a few spots along it, in case software rendering hit-tests a
    # pixel off): the app tells when a drag began. If none took, the page may not have drawn
    # the new camera yet (one CI run): set it again and retry. A spot that misses can only be
    # told by waiting, so the first round waits briefly (a hit reaches the app in well under a
    # second on a quiet machine); then every spot again with the long wait a loaded one needs.
    # (No render request in between: in one loaded run, a render asked for mid-drag left the
    # gizmo where it was.)
    for patience in (3.0, 20.0):
        for offset in ((-0.6, -1.0, 0.8), (-0.5, -1.1, 0.7)):
            look(client, center, offset)
            for frac in (0.55, 0.7, 0.4, 0.85):
                a, b = project(
                    client.camera,
                    np.array([center + [frac * s, 0, 0], center + [frac * s + 0.25, 0, 0]]),
                )
                page.mouse.move(*a)
                page.mouse.down()
                page.mouse.move(*(a + (b - a) / 6))
                if wait(lambda: key in app.edit_layer.dragging, patience):
                    grabbed = True
                    break
                page.mouse.up()
                # A drag that began late ends with this release; wait for the app to see it.
                wait(lambda: key not in app.edit_layer.dragging, patience)
            if grabbed:
                break
        if grabbed:
            break
    assert grabbed, f"no spot along the {key} gizmo's x arrow started a drag"
    for k in range(2, 7):
        page.mouse.move(*(a + (b - a) * k / 6))
    # The browser throttles gizmo updates; release once the app holds the pulled pose.
    assert wait(lambda: gizmo.position[0] > center[0] + 0.1, 60.0)
    page.mouse.up()
    assert wait(lambda: key not in app.edit_layer.dragging, 60.0)


def test_dragging_the_goal_gizmo_changes_the_planned_path(browser, app):
    page, client = open_page(browser, app)
    try:
        goal = np.array(app.session.state.goal.position)
        end_before = app.path_layer.global_points[-1].copy()
        v0 = app.session.state.version
        _pull_gizmo_x(page, client, app, GOAL, goal)
        assert wait(lambda: app.session.state.goal.position[0] > goal[0] + 0.1, 60.0)
        assert app.wait_drawn(300)
        assert app.session.state.version > v0
        new_goal = np.array(app.session.state.goal.position)
        end_after = app.path_layer.global_points[-1]
        assert np.linalg.norm(end_after[:2] - new_goal[:2]) < 0.1
        assert np.linalg.norm(end_after - end_before) > 0.1
        assert app.path_layer.drawn_version == app.session.state.version
    finally:
        page.close()


def _box(app, oid: int):
    return dict(app.session.state.obstacles)[oid]


def test_dragging_a_virtual_box_moves_it_in_the_session_and_replans(browser, app):
    """The operator's box edit, end to end: a box's gizmo pulled in the page moves the box in
    the session, and the plan drawn is the one for its new place."""
    oid = app.session.add_obstacle((0.3, -0.45, 0.1), (0.2, 0.2, 0.2))
    assert app.wait_drawn(300) and GizmoKey.obstacle(oid) in app.edit_layer.gizmos
    page, client = open_page(browser, app)
    try:
        box = _box(app, oid)
        v0 = app.session.state.version
        _pull_gizmo_x(page, client, app, GizmoKey.obstacle(oid), box.center)
        assert wait(lambda: _box(app, oid).center[0] > box.center[0] + 0.1, 60.0)
        assert app.wait_drawn(300)
        after = _box(app, oid)
        assert after.size == box.size and after.center[1:] == pytest.approx(box.center[1:])
        assert app.session.state.version > v0
        assert app.path_layer.drawn_version == app.session.state.version
        assert app.session.snapshot().state.obstacles == app.session.state.obstacles
    finally:
        page.close()
        app.remove_obstacle(oid)
        assert app.wait_drawn(300)


def test_add_box_button_reaches_the_session_and_a_second_page_sees_it(browser, app):
    page1, c1 = open_page(browser, app)
    page2, c2 = open_page(browser, app)
    try:
        target = np.array([0.5, -0.3, 0.0])
        for c in (c1, c2):
            look(c, target, offset=(-0.8, -1.4, 1.2))
        before = render_client(c2, 320, 240, settle=3, timeout=120)  # as the render below
        n = len(app.session.state.obstacles)
        page1.get_by_role("button", name="Add box").click()
        assert wait(lambda: len(app.session.state.obstacles) == n + 1)
        oid, box = app.session.state.obstacles[-1]
        assert np.linalg.norm(np.asarray(box.center[:2]) - target[:2]) < 0.3  # in front of page 1
        assert app.wait_drawn(300)
        # GUI state is shared: the second page lists the new box ...
        page2.get_by_text(f"box #{oid}:").first.wait_for(timeout=20_000)
        # ... and draws it.
        after = c2.get_render(height=240, width=320, transport_format="png", timeout=120)
        diff = np.abs(after[:, :, :3].astype(int) - before[:, :, :3].astype(int)).sum(axis=2)
        assert np.mean(diff > 30) > 0.005
        app.remove_obstacle(oid)
        assert app.wait_drawn(300)
    finally:
        page1.close()
        page2.close()
