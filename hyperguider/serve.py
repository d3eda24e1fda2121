"""`hyperguider serve`: the process's composition root. It builds the session, the desktop app
(behind its gate), the XR bridge and the signal handling, and tears them down in order.

The front ends are peers that know nothing of each other: `app` draws the session for viser,
`xr` bridges it to headsets; only this module holds both. Something new that runs beside them
for the life of the process (a bridge, a recorder) is one more `Part` in `_start_parts`.
"""

from __future__ import annotations

import logging
import signal
import ssl
import threading
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from .access import AccessError, check_token, is_loopback, new_token
from .app import OperatorApp
from .preflight import DEFAULT_PORT, check_port, check_session_target, pick_port
from .session import Session, load_session

log = logging.getLogger(__name__)


class Part(Protocol):
    """Anything `serve` runs beside the app until shutdown."""

    banner: str
    """The line `serve` prints for it once everything started ("" for none)."""

    def close(self) -> None: ...


@dataclass(frozen=True)
class Access:
    """Who may connect, the same for the desktop port and the XR port."""

    token: str | None
    """The access token (None: `--no-token`, loopback only)."""
    tls: tuple[str, str] | None = None
    """(cert, key) PEM files: both ports serve HTTPS/WSS."""
    origins: tuple[str, ...] = ()
    """Origins allowed besides each port's own (`--allow-origin`)."""

    @classmethod
    def for_host(
        cls,
        host: str,
        token: str | None,
        *,
        no_token: bool = False,
        tls: tuple[str, str] | None = None,
        origins: tuple[str, ...] = (),
    ) -> Access:
        """The checked settings: a token by default (random unless given), none only when the
        operator opts out on loopback."""
        if no_token:
            if not is_loopback(host):
                raise AccessError(f"--no-token is for loopback only; {host} needs the token")
            if token is not None:
                raise AccessError("--token and --no-token contradict each other")
            return cls(None, tls, tuple(origins))
        return cls(check_token(token) if token else new_token(), tls, tuple(origins))

    def server_tls(self) -> ssl.SSLContext | None:
        if self.tls is None:
            return None
        from .xr.cert import server_tls

        return server_tls(*self.tls)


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
    no_token: bool = False,
    tls: tuple[str, str] | None = None,
    origins: tuple[str, ...] = (),
    learn_on_edit: int = 10,
    foxglove_port: int | None = None,
) -> None:
    """Run the operator app and the XR bridge (docs/xr.md: on `xr_port`, default the desktop
    port + 1) and, with `foxglove_port`, the live Foxglove view on loopback
    (docs/foxglove.md) until SIGINT (Ctrl-C) or SIGTERM; prints both URLs, the access token inside.
    Either signal stops it cleanly: edits are refused, the session is saved, the planner
    thread stops, clients are disconnected, and `serve` returns.

    Both ports want the access token (`token`, else a random one; `no_token` opts out on
    loopback) and a same-origin browser (`origins`: more Origins to allow); `tls` = (cert,
    key) makes both serve HTTPS/WSS. See docs/security.md.

    The session is built (or resumed from `session_file`, which brings its own scene, robot
    and voxel size, see docs/sessions.md) before the server starts, so a bad scene or robot
    fails before any URL is printed. `port`: None tries 8080 and the next free ones (and says
    so); an explicit port that is busy is an error. The session is autosaved after every edit
    and learning iteration, atomically, to `session_file` when one is named, else to
    `autosave` (default: `default_autosave_path(scene)`); the path is printed."""
    access = Access.for_host(host, token, no_token=no_token, tls=tls, origins=origins)
    context = access.server_tls()
    _say_access(host, access)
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
    session = load_session(resume, autoplan=True) if resume is not None else Session(scene, robot)
    from .scene_info import load_warnings

    snap = session.snapshot()
    # the planner's copy with the boxes; before it has published one, the model's (box-free)
    standable = snap.standable.cells if snap.standable is not None else session.model.standable
    for line in load_warnings(session.model, standable):
        print(f"warning: {line}", flush=True)
    try:
        autosave.parent.mkdir(parents=True, exist_ok=True)
        app = OperatorApp(
            session=session,
            host=host,
            port=port,
            export_dir=export_dir,
            autosave=autosave,
            learn_on_edit=learn_on_edit,  # the operator's app learns on every commit
            token=access.token,
            no_token=access.token is None,
            tls=context,
            origins=access.origins,
        )
    except BaseException:
        session.close()
        raise
    stop = threading.Event()
    previous = _stop_on_signals(stop)
    parts: list[Part] = []
    try:
        xr_port = port + 1 if xr_port is None else xr_port
        parts += _start_parts(app, host, xr_port, access, foxglove_port)
        print(
            f"HyperGuider: {app.session.scene.name} with {app.session.robot.name} at {app.url}",
            flush=True,
        )
        for part in parts:
            if part.banner:
                print(part.banner, flush=True)
        if resume is not None:
            print(f"resumed {resume}; autosaving to it", flush=True)
        elif session_file is not None:
            print(f"new session, will save to {autosave}", flush=True)
        else:
            print(f"autosaving the session to {autosave} (resume with --session)", flush=True)
        if open_browser:
            webbrowser.open(app.url)
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        try:
            saved = _shut_down(app, parts)  # a second signal meanwhile is only noted
        finally:
            _restore_signals(previous)
    print(
        f"stopped; the session is saved in {autosave}"
        if saved
        else f"stopped; WARNING: the last save of {autosave} failed, its journal keeps the edits",
        flush=True,
    )


def _say_access(host: str, access: Access) -> None:
    if access.token is None:
        print("--no-token: any process on this machine can open the app (Origin still checked)")
    elif not is_loopback(host):
        tls_note = (
            "both serve HTTPS/WSS with the given certificate"
            if access.tls is not None
            else "without --tls-cert/--tls-key the token travels in clear text"
        )
        print(
            f"serving on {host}: the desktop app and the XR bridge require the access token "
            f"printed in their URLs; {tls_note}. See docs/security.md."
        )


class _XRPart:
    """The XR bridge, with the line `serve` prints for it."""

    def __init__(self, app: OperatorApp, host: str, port: int, access: Access) -> None:
        from .xr import XRBridge

        self.bridge = XRBridge(
            lambda: app.session,
            host=host,
            port=port,
            token=access.token,
            tls=access.tls,
            allowed_origins=access.origins,
        )
        self.banner = f"XR: {self.bridge.url}"

    def close(self) -> None:
        self.bridge.close()


class _FoxglovePart:
    """The live Foxglove view (loopback only: its protocol carries no token)."""

    def __init__(self, app: OperatorApp, port: int) -> None:
        from .export.foxglove_live import FoxgloveLive

        self.live = FoxgloveLive(lambda: app.session, port=port)
        self.banner = f"Foxglove: {self.live.url} (Open connection → Foxglove WebSocket)"

    def close(self) -> None:
        self.live.close()


def _start_parts(
    app: OperatorApp, host: str, xr_port: int, access: Access, foxglove_port: int | None = None
) -> list[Part]:
    """Start what runs beside the app (the XR bridge, the live Foxglove view), in order; on a
    failure close those started and raise. The caller closes them at shutdown, in the reverse
    order. A new part is one more `started.append(...)` here and its option in `serve`."""
    started: list[Part] = []
    try:
        started.append(_XRPart(app, host, xr_port, access))
        if foxglove_port is not None:
            started.append(_FoxglovePart(app, foxglove_port))
    except BaseException:
        for part in reversed(started):
            part.close()
        raise
    return started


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


def _shut_down(app: OperatorApp, parts: list[Part]) -> bool:
    """Stop accepting edits, then the parts, then the app (its gate, final save, planner
    thread, viser and its clients); True when the session file holds the last edit."""
    try:
        app.session.edits.refuse("the server is shutting down")
    except Exception:  # a session being swapped: closing it below still saves
        log.debug("could not close edits before shutdown", exc_info=True)
    for part in reversed(parts):
        try:
            part.close()
        except Exception:
            log.exception("closing %s failed", type(part).__name__)
    return app.close()


__all__ = ["Access", "Part", "default_autosave_path", "serve"]
