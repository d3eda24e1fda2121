"""What the operator's browser shows, in a real headless Chromium (Playwright, software WebGL),
with the app's own look (shadows, the environment map, the robot's meshes): the scene loads
and a render of it is not blank, and the Screenshot button writes a PNG of the page and offers
it. The edits made in a browser (gizmo drags, Add box, a second page) are in
test_browser_edits.py, on a cheaper look, so that xdist's `--dist loadfile` can run the two
files on two workers."""

from __future__ import annotations

import numpy as np
import pytest
from _app_scenes import tiny_scene
from _browser_page import busy, open_page

from hyperguider.app import OperatorApp, free_port
from hyperguider.app._export import render_client
from hyperguider.session import Session

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    a = OperatorApp(
        session=Session(tiny_scene()), port=free_port(), export_dir=tmp_path_factory.mktemp("ex")
    )
    assert a.wait_drawn(300)
    yield a
    a.close()


def test_scene_loads_and_a_screenshot_is_not_blank(browser, app):
    page, client = open_page(browser, app)
    try:
        # Again until two frames agree: all loaded. The first frame compiles the look's shadow
        # and PBR shaders and the robot's meshes in software WebGL: over 60 s at load 9 here.
        img = render_client(client, 400, 300, settle=3, timeout=240)
        assert img.shape[:2] == (300, 400)
        assert busy(img) > 0.1, "the render shows almost nothing but background"
        assert img[:, :, :3].std() > 10
        assert page.get_by_text("HyperGuider").first.is_visible()
    finally:
        page.close()


def test_the_screenshot_button_writes_a_png_of_the_page_and_offers_it(browser, app):
    from PIL import Image

    app.controls.toggles["robot"].value = False  # software WebGL: go1's meshes slow each frame
    app.set_layer("robot", False)
    before = set(app.export_dir.glob("screenshot-*.png"))
    # A small page: the button renders the client's whole view, slow in software WebGL.
    page, _ = open_page(browser, app, {"width": 640, "height": 480})
    try:
        page.set_default_timeout(180_000)  # software WebGL on a loaded machine is slow to answer
        button = page.get_by_role("button", name="Screenshot (PNG)")
        page.get_by_text("Session", exact=True).first.click()  # open the collapsed folder
        button.wait_for()
        with page.expect_download(timeout=120_000) as download:
            button.click()
        assert download.value.suggested_filename.startswith("screenshot-")
        (shot,) = set(app.export_dir.glob("screenshot-*.png")) - before
        img = np.asarray(Image.open(shot).convert("RGBA"))
        assert img.shape[0] > 50 and img.shape[1] > 50
        assert busy(img) > 0.1 and img[:, :, :3].std() > 10  # the scene, not a blank frame
    finally:
        page.close()
