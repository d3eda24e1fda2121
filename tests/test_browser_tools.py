"""The app's viser tools in a real headless Chromium (one page, the tiny scene, robot hidden):
a hotkey picks the click tool, a click on the canvas places the goal under the pointer,
Ctrl+Z undoes it, the upload button sends a scene through viser's file transfer, and the
plots panel floats. The app runs the report look (no shadow maps, no environment map), which
software WebGL draws about ten times faster than the app's own (test_browser.py keeps that):
the tools' traffic between page and session does not depend on the look."""

from __future__ import annotations

import time

import numpy as np
import pytest
from _app_scenes import tiny_scene

from hyperguider.app import OperatorApp, free_port
from hyperguider.app._export import project, wait_for_client
from hyperguider.session import Session

pytestmark = pytest.mark.browser


def _wait(pred, timeout=60.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def _camera_settled(client, timeout=60.0) -> bool:
    """The camera the page reports is the same one second apart."""
    prev = None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        cur = tuple(client.camera.position)
        if cur == prev:
            return True
        prev = cur
        time.sleep(1.0)
    return False


def test_hotkey_click_to_place_undo_and_upload_in_a_browser(browser, tmp_path):
    app = OperatorApp(
        session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path, look="report"
    )
    try:
        assert app.wait_drawn(300)
        app.controls.toggles["robot"].value = False  # software WebGL: keep frames cheap
        known = set(app.server.get_clients())
        page = browser.new_page(viewport={"width": 1000, "height": 700})
        page.goto(app.url)
        client = wait_for_client(app.server, timeout=60, known=known)
        page.get_by_text("Learning plots").first.wait_for(timeout=30_000)  # the floating panel
        # The page's own camera (the app's initial one), once it has stopped moving.
        client.get_render(height=60, width=80, timeout=120)  # a barrier: the page is drawn
        assert _camera_settled(client)
        target = np.array([0.6, -0.2, 0.0])
        # A hotkey picks the tool (the canvas has the focus, not a panel field).
        page.mouse.click(480, 40)  # no tool yet: nothing happens
        page.keyboard.press("1")
        assert _wait(lambda: app.controls.click.tool == "goal")
        # Messages reach the page in order: once it answers a render, it listens for clicks.
        client.get_render(height=60, width=80, timeout=120)
        x, y = project(client.camera, target[None])[0]
        assert 100 < x < 600 and 100 < y < 600, (x, y)  # clear of the panels
        v0, goal0 = app.session.state.version, app.session.state.goal
        page.mouse.click(x, y)
        assert _wait(lambda: app.session.state.version == v0 + 1, 120), (x, y, app.notes())
        goal = np.asarray(app.session.state.goal.position)
        # The pixel's ray meets the ground within a pixel or two of the target.
        assert np.linalg.norm(goal[:2] - target[:2]) < 0.05
        assert goal[2] == pytest.approx(app.session.robot.standing_height, abs=1e-6)
        assert app.controls.click.placed == 1
        page.keyboard.press("Escape")
        assert _wait(lambda: app.controls.click.tool == "none")
        page.keyboard.press("Control+z")
        assert _wait(lambda: app.session.state.goal == goal0)
        page.keyboard.press("Control+Shift+z")
        assert _wait(lambda: app.session.state.goal.position[0] == pytest.approx(goal[0]))

        # The upload button: a scene file through viser's file transfer opens that scene.
        text = (
            '[scene]\nname = "uploaded"\nvoxel_size = 0.05\nrobot = "go1"\n'
            'ground = { min = [-0.8, -0.8], max = [1.8, 0.8], terrain = "concrete" }\n'
            "start = { position = [-0.4, 0.0, 0.28] }\ngoal = { position = [1.4, 0.2, 0.28] }\n"
        )
        old = app.session
        page.locator("input[type=file]").first.set_input_files(
            files=[{"name": "uploaded.toml", "mimeType": "text/plain", "buffer": text.encode()}]
        )
        assert _wait(lambda: app.session is not old, 300)
        assert app.session.scene.name == "uploaded"
        assert app.wait_drawn(300)
        page.get_by_text("opening the scene").first.wait_for(timeout=30_000)
        page.close()
    finally:
        app.close()
