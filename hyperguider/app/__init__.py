"""The viser operator app: `OperatorApp` shows one Session to browsers (behind its gate, see
`_gate.py` and docs/security.md), `render_png` makes a screenshot headless. `hyperguider.serve`
runs it as a process, beside the XR bridge."""

from __future__ import annotations

import logging
import math
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from ..browser import BrowserNotFound, render_ready
from ..preflight import check_output_file
from ._app import OperatorApp as OperatorApp
from ._export import CAMERA_FOV, write_png
from ._export import RenderError as RenderError
from ._gate import GateError as GateError
from ._render import LOOKS
from ._render import RenderContext as RenderContext
from ._scene_layer import GHOST_OPACITY
from ._views import VIEWS as VIEWS
from ._views import Shot, view_shot
from ._views import ViewError as ViewError

log = logging.getLogger(__name__)

__all__ = [
    "VIEWS",
    "OperatorApp",
    "RenderContext",
    "RenderError",
    "ViewError",
    "GateError",
    "free_port",
    "render_app",
    "render_png",
]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


SCENE_CUT = "scene"
"""`render_png(cut_above=SCENE_CUT)`: the scene file's own `cut_above` (none when it has none)."""


def render_png(
    scene: str,
    out: Path,
    *,
    session_file: str | Path | None = None,
    width: int = 1280,
    height: int = 720,
    robot: str | None = None,
    camera: tuple | None = None,
    view: str = "iso",
    cut_above: float | None | str = SCENE_CUT,
    ghost: bool = False,
    frame: int | None = None,
    look: str = "report",
    learn: int = 0,
    setup=None,
    context: RenderContext | None = None,
) -> Path:
    """Screenshot of `scene` with its plan and robot: serve headless on a free loopback port,
    wait for the plan, render through headless Chromium.

    camera: optional (position, look_at), else the named `view` (iso, top, side, follow;
    see `_views.py`); cut_above: hide geometry above this height (m), None for no cut, default
    the scene file's; ghost: draw the cut-away part faint instead; frame: the local-path state
    the robot shows (default the last); look: "report" (fast, flat light) or "app" (the
    operator's look, slow in software WebGL); learn: learning iterations to run first;
    setup: optional callable(app) run before planning finishes (docs, tests); context: a
    RenderContext whose browser is reused (a report rendering in a loop)."""
    width, height = int(width), int(height)
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise RenderError(f"width and height must be 16..4096 pixels, got {width}x{height}")
    if view not in VIEWS:
        raise ViewError(f"unknown view {view!r}; choose one of {', '.join(VIEWS)}")
    if look not in LOOKS:
        raise RenderError(f"unknown look {look!r}; choose one of {', '.join(LOOKS)}")
    # Everything that needs no work is checked before the seconds of loading and planning.
    out = check_output_file(out, (".png",))
    try:
        render_ready()
    except BrowserNotFound as exc:
        raise RenderError(str(exc)) from None
    with tempfile.TemporaryDirectory(prefix="hyperguider-render-") as tmp:
        app = OperatorApp(
            scene,
            robot,
            host="127.0.0.1",
            port=0,  # the gate takes a free port; its URL carries the token
            session_file=session_file,
            export_dir=Path(tmp),
            look=look,
        )
        try:
            if setup is not None:
                setup(app)
            if learn:
                app.session.learn(int(learn), wait=True)
            return render_app(
                app,
                out,
                width=width,
                height=height,
                camera=camera,
                view=view,
                cut_above=cut_above,
                ghost=ghost,
                frame=frame,
                context=context,
            )
        finally:
            app.close()


def render_app(
    app: OperatorApp,
    out: Path,
    *,
    width: int = 1280,
    height: int = 720,
    camera: tuple | None = None,
    view: str = "iso",
    cut_above: float | None | str = SCENE_CUT,
    ghost: bool = False,
    frame: int | None = None,
    context: RenderContext | None = None,
) -> Path:
    """Screenshot of a running app once its plan is drawn (arguments as in `render_png`).
    With a `context`, rendering the same app again reuses its connected page: a report that
    renders many frames or views of one plan pays for the page load once."""
    width, height = int(width), int(height)
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise RenderError(f"width and height must be 16..4096 pixels, got {width}x{height}")
    out = check_output_file(out, (".png",))
    if not app.wait_drawn(timeout=300):
        raise RenderError("planning did not finish within 300 s")
    shot = _shot(app, camera, view, cut_above, ghost, frame, width / height)
    own = None
    if context is None:
        context = own = RenderContext()
    try:
        t0 = time.perf_counter()
        image = context.shoot(
            app.server, app.url, shot, width, height, offscreen=app.look == "report"
        )
        log.info("rendered in %.1f s", time.perf_counter() - t0)
    finally:
        if own is not None:
            own.close()
    return write_png(image, Path(out))


def _shot(app: OperatorApp, camera, view, cut_above, ghost, frame, aspect: float) -> Shot:
    """Set the app's cut and robot frame for a render and return its camera."""
    scene = app.session.scene
    if isinstance(cut_above, str):
        cut_above = getattr(scene, "cut_above", None)
    app.scene_layer.set_cut(cut_above, GHOST_OPACITY if ghost else 0.0)
    states = app.robot_layer.states
    trunk = None
    if states:
        k = len(states) - 1 if frame is None else int(np.clip(int(frame), 0, len(states) - 1))
        app.robot_layer.show(k)
        s = states[k]
        R = np.asarray(s.rotation, float)
        trunk = (np.asarray(s.position, float), math.atan2(R[1, 0], R[0, 0]))
    if camera is not None:
        pos, look = (np.asarray(v, float).reshape(3) for v in camera)
        return Shot(pos, look, CAMERA_FOV)
    return view_shot(view, scene, fov=CAMERA_FOV, aspect=aspect, cut_above=cut_above, trunk=trunk)
