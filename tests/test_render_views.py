"""`render`'s views in a real headless Chromium: the floor-plan view (top, cut away above
1 m) of a building shows the path that its ceiling hides, seen in the image's pixels."""

from __future__ import annotations

import os

import numpy as np
import pytest
from _app_scenes import indoor_scene
from PIL import Image

from hyperguider.app import SCENE_CUT, OperatorApp, RenderContext, _shot, free_port, render_app
from hyperguider.app._path_layer import GLOBAL_COLOR
from hyperguider.browser import BrowserNotFound, render_ready
from hyperguider.session import Session

pytestmark = pytest.mark.browser


def _path_pixels(png) -> np.ndarray:
    """(N, 2) x, y of the pixels in the global path's blue (lines are unlit; a thin line is
    blended with the floor's grey at its edges, so: clearly blue, in the path's proportions)."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    assert GLOBAL_COLOR[2] - GLOBAL_COLOR[0] > 150 and GLOBAL_COLOR[2] - GLOBAL_COLOR[1] > 100
    ys, xs = np.nonzero((b - r > 60) & (b - g > 30))
    return np.column_stack([xs, ys])


def test_top_view_cut_above_one_metre_shows_the_path_indoors(tmp_path):
    try:
        render_ready()
    except BrowserNotFound as exc:
        if os.environ.get("CI"):
            pytest.fail(str(exc))
        pytest.skip(str(exc))
    app = OperatorApp(
        session=Session(indoor_scene()), port=free_port(), export_dir=tmp_path, look="report"
    )
    try:
        assert app.wait_drawn(300)
        # The scene file's cut_above (1.0 m) is where the app's cut and its slider start.
        assert app.scene_layer.cut_above == 1.0 and app.controls.cut.value == 1.0
        # Only the global path, so that its colour is not under the trunk poses or the robot.
        for layer in ("local", "footholds", "robot", "passage"):  # its label is over the path
            app.set_layer(layer, False)
        for gizmo in app.edit_layer.gizmos.values():  # their rings are blue too
            gizmo.visible = False
        with RenderContext() as ctx:
            cut = render_app(app, tmp_path / "cut.png", view="top", cut_above=1.0,
                             width=400, height=300, context=ctx)  # fmt: skip
            whole = render_app(app, tmp_path / "whole.png", view="top", cut_above=None,
                               width=400, height=300, context=ctx)  # fmt: skip
            assert ctx.renders == 2
        seen = _path_pixels(cut)
        # The path runs 1.8 m from start to goal (x), about 100 px/m in this view.
        assert len(seen) > 80, f"only {len(seen)} path pixels in the floor plan"
        assert np.ptp(seen[:, 0]) > 120 and np.ptp(seen[:, 1]) < 30
        # The same view without the cut looks at the ceiling: the test can fail.
        assert len(_path_pixels(whole)) < 5
        # A render's default cut is the scene file's.
        _shot(app, None, "top", SCENE_CUT, False, None, 4 / 3)
        assert app.scene_layer.cut_above == 1.0
    finally:
        app.close()


def test_render_out_writes_a_png_of_the_scene(tmp_path, capsys):
    """`hyperguider render --out` end to end, as the README shows it (on a small scene)."""
    from _kill_harness import TINY_TOML

    from hyperguider.cli import main

    try:
        render_ready()
    except BrowserNotFound as exc:
        if os.environ.get("CI"):
            pytest.fail(str(exc))
        pytest.skip(str(exc))
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_TOML)
    out = tmp_path / "shot.png"
    argv = ["render", "--scene", str(scene), "--out", str(out), "--width", "320", "--height", "240"]
    assert main(argv) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    rgb = np.asarray(Image.open(out).convert("RGB"), dtype=int)
    assert rgb.shape == (240, 320, 3)
    # Not one flat colour: the floor, the step and the path are in it.
    assert rgb.std() > 10 and len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50
    assert len(_path_pixels(out)) > 20
