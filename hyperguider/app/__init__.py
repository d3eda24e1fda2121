"""The viser operator app: `serve` runs it for browsers, `render_png` makes a screenshot headless.

viser has no authentication, no TLS and no Origin check: serve on 127.0.0.1 (the default) and
read docs/security.md before binding another address."""

from __future__ import annotations

import ipaddress
import logging
import math
import secrets
import signal
import socket
import tempfile
import threading
import time
import webbrowser
from pathlib import Path

import numpy as np

from ..browser import BrowserNotFound, render_ready
from ..preflight import (
    DEFAULT_PORT,
    InputError,
    check_output_file,
    check_port,
    check_session_target,
    pick_port,
)
from ..session import Session, load_session
from ._app import OperatorApp as OperatorApp
from ._export import CAMERA_FOV, write_png
from ._export import RenderError as RenderError
from ._gate import TokenGate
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
    "default_autosave_path",
    "free_port",
    "render_app",
    "render_png",
    "serve",
]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def default_autosave_path(scene: str) -> Path:
    """Where `serve` autosaves when no --session file is named: the user's data folder
    (platformdirs), never the current folder (which may be someone's git checkout)."""
    import platformdirs

    stem = Path(str(scene)).stem or "session"
    return platformdirs.user_data_path("hyperguider") / "autosave" / f"{stem}.hgsession"


def serve(
    scene: str = "stairs10",
    robot: str | None = None,
    *,
    host: str = "127.0.0.1",
    port: int | None = None,
    session_file: str | Path | None = None,
    export_dir: Path = Path("hyperguider-exports"),
    open_browser: bool = False,
    autosave: Path | None = None,
    xr_port: int | None = None,
    token: str | None = None,
    tls: tuple[str, str] | None = None,
    learn_on_edit: int = 10,
    foxglove_port: int | None = None,
) -> None:
    """Run the operator app and the XR bridge (docs/xr.md: on `xr_port`, default the desktop
    port + 1; `token`, `tls` = (cert, key)) and, with `foxglove_port`, the live Foxglove view
    on loopback (docs/foxglove.md) until SIGINT (Ctrl-C) or SIGTERM; prints both URLs.
    Either signal stops it cleanly: edits are refused, the session is saved, the planner
    thread stops, clients are disconnected, and `serve` returns.

    On a non-loopback `host` both the desktop app (behind `TokenGate`) and the XR bridge
    require an access token (`token`, else a random one), printed inside the URLs.

    The session is built (or resumed from `session_file`, which brings its own scene, robot
    and voxel size, see docs/sessions.md) before the server starts, so a bad scene or robot
    fails before any URL is printed. `port`: None tries 8080 and the next free ones (and says
    so); an explicit port that is busy is an error. The session is autosaved after every edit
    and learning iteration, atomically, to `session_file` when one is named, else to
    `autosave` (default: `default_autosave_path(scene)`); the path is printed."""
    gated = not _is_loopback(host)
    if gated:
        token = token or secrets.token_urlsafe(16)
        tls_note = (
            "both serve HTTPS/WSS with the given certificate"
            if tls is not None
            else "without --tls-cert/--tls-key the token travels in clear text"
        )
        print(
            f"serving on {host}: the desktop app and the XR bridge require the access token "
            f"printed in their URLs; {tls_note}. See docs/security.md."
        )
    resume = None
    if session_file is not None:
        target, exists = check_session_target(session_file)
        resume = target if exists else None
        autosave = target
    if autosave is None:
        autosave = default_autosave_path(scene)
    if port is None:
        port = pick_port(host, DEFAULT_PORT)
        if port != DEFAULT_PORT:
            print(f"port {DEFAULT_PORT} is busy; using {port}", flush=True)
    else:
        check_port(host, port)
    if resume is not None:
        session = load_session(resume, autoplan=True)
    else:
        session = Session(scene, robot)
    from ..scene_info import load_warnings

    for line in load_warnings(session.world):
        print(f"warning: {line}", flush=True)
    try:
        autosave.parent.mkdir(parents=True, exist_ok=True)
        app = OperatorApp(
            session=session,
            host="127.0.0.1" if gated else host,
            port=free_port() if gated else port,
            export_dir=export_dir,
            autosave=autosave,
            learn_on_edit=learn_on_edit,  # the operator's app learns on every commit
        )
    except BaseException:
        session.close()
        raise
    stop = threading.Event()
    previous = _stop_on_signals(stop)
    xr = gate = live = None
    try:
        url = app.url
        if gated:
            from ..xr.cert import lan_address, server_tls

            context = server_tls(*tls) if tls is not None else None
            gate = TokenGate(host, port, app.server.get_port(), token, tls=context)
            shown = lan_address() if host in ("0.0.0.0", "", "::") else host
            scheme = "https" if context is not None else "http"
            url = f"{scheme}://{shown}:{gate.port}/?token={token}"
        elif port and app.server.get_port() != port:
            raise InputError(f"port {port} on {host} was taken while the session loaded")
        from ..xr import XRBridge

        xr_port = port + 1 if xr_port is None else xr_port
        xr = XRBridge(lambda: app.session, host=host, port=xr_port, token=token, tls=tls)
        print(
            f"HyperGuider: {app.session.scene.name} with {app.session.robot.name} at {url}",
            flush=True,
        )
        print(f"XR: {xr.url}", flush=True)
        if foxglove_port is not None:
            from ..export.foxglove_live import FoxgloveLive

            live = FoxgloveLive(lambda: app.session, port=foxglove_port)
            print(f"Foxglove: {live.url} (Open connection → Foxglove WebSocket)", flush=True)
        if resume is not None:
            print(f"resumed {resume}; autosaving to it", flush=True)
        elif session_file is not None:
            print(f"new session, will save to {autosave}", flush=True)
        else:
            print(f"autosaving the session to {autosave} (resume with --session)", flush=True)
        if open_browser:
            webbrowser.open(url)
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        try:
            saved = _shut_down(app, xr, gate, live)  # a second signal meanwhile is only noted
        finally:
            _restore_signals(previous)
    print(
        f"stopped; the session is saved in {autosave}"
        if saved
        else f"stopped; WARNING: the last save of {autosave} failed, its journal keeps the edits",
        flush=True,
    )


def _stop_on_signals(stop: threading.Event) -> dict:
    """SIGTERM and SIGINT set `stop` (the main loop then shuts down cleanly). A second signal
    only says that the shutdown is under way: Ctrl-C under `timeout` or a supervisor reaches
    the process twice (from the terminal and forwarded), and a handler cannot tell how far
    apart they came (it runs when the main thread next can, maybe after a join). A third gets
    the default action: quit without the final save. Only the main thread can install
    handlers: elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    count = [0]

    def handler(signum, frame) -> None:
        count[0] += 1
        if count[0] == 1:
            log.info("signal %s: shutting down", signal.Signals(signum).name)
            stop.set()
        elif count[0] == 2:
            print("shutting down: saving the session (signal again to quit without saving)")
        else:
            print("quitting without the final save (the journal keeps the edits)")
            _restore_signals(previous)
            signal.raise_signal(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    return previous


def _restore_signals(previous: dict) -> None:
    for sig, old in previous.items():
        try:
            signal.signal(sig, old)
        except (ValueError, TypeError):  # not the main thread, or an unset handler
            pass


def _shut_down(app: OperatorApp, xr, gate, live=None) -> bool:
    """Stop accepting edits, then the bridges, then the app (final save, planner thread, viser
    and its clients); True when the session file holds the last edit."""
    try:
        app.session.refuse_edits("the server is shutting down")
    except Exception:  # a session being swapped: closing it below still saves
        log.debug("could not close edits before shutdown", exc_info=True)
    for part in (gate, xr, live):
        if part is not None:
            part.close()
    return app.close()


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
            port=free_port(),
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
