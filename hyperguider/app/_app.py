"""The operator app: one viser server, one Session (swapped when the operator picks another
scene, robot or voxel size), the drawn layers and the controls.

Threads: session events arrive on the planner thread and only mark redraw flags; one draw
thread (`DrawScheduler` + `Painter`) redraws from `session.snapshot()`, so a view never mixes
two results; gizmo drags go through the edit pump; GUI callbacks run on viser's pool and only
call session edits. The rooms: `_redraw.py` (flags, draw thread), `_painter.py` (one pass),
`_status.py` (the status panel, pure), `_actions.py` (operator actions and placement),
`_notices.py` (notices, errors, the guard), `_files.py` (save and export), `_switch.py`
(swapping sessions), `_simulate.py` (the Simulate button's replays), `_hosts.py` (what each
panel component needs of the app)."""

from __future__ import annotations

import logging
import secrets
import ssl
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from ..access import new_token
from ..session import (
    EditApplied,
    Event,
    GlobalPathReady,
    IterationFinished,
    LearningFinished,
    LocalProgress,
    OperatorNotice,
    PlanningFailed,
    PreviewReady,
    Session,
    StatusChanged,
    read_session_file,
    resume_into,
)
from . import _export, _wslog
from ._actions import ActionLayers, OperatorActions
from ._controls import Controls
from ._edit_layer import EditHooks, EditLayer
from ._files import SESSION_SUFFIX as SESSION_SUFFIX
from ._files import SessionFiles
from ._gate import TokenGate, admit_gate_only
from ._map_layer import MapLayer
from ._notices import Notice as Notice
from ._notices import Notices
from ._painter import Layers, Painter, PaintSources
from ._passage_layer import PassageLayer
from ._path_layer import PathLayer
from ._preview_layer import PreviewLayer
from ._redraw import DrawScheduler, Redraw
from ._robot_layer import RobotLayer
from ._scene_layer import SceneLayer
from ._simulate import Simulation
from ._switch import SessionSwitcher

log = logging.getLogger(__name__)


class OperatorApp:
    """The viser front end of one Session, behind its gate on `host:port` (`url` opens it).
    `close()` stops it (also on `with`)."""

    painter: Painter
    switcher: SessionSwitcher

    def __init__(
        self,
        scene="stairs10",
        robot: str | None = None,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        session: Session | None = None,
        session_file: str | Path | None = None,
        export_dir: str | Path = Path("hyperguider-exports"),
        voxel_size: float | None = None,
        autosave: str | Path | None = None,
        look: str = "app",
        learn_on_edit: int = 0,
        token: str | None = None,
        no_token: bool = False,
        tls: ssl.SSLContext | None = None,
        origins: tuple[str, ...] = (),
    ) -> None:
        """look: "app", or "report" for a headless render (see `_render.py`).

        Access (`_gate.py`, docs/security.md): viser listens on 127.0.0.1 at a port of its own
        and answers only the gate, which listens on `host:port` and wants `token` (None: a
        random one; `no_token`: none, loopback only) and a same-origin browser (`origins`:
        more Origins to allow); `tls` makes it serve HTTPS/WSS."""
        self.export_dir = Path(export_dir)
        self.look = look
        self.learn_on_edit = int(learn_on_edit)
        """Learning iterations each committed edit runs (drag end, a rested gizmo, a panel
        edit; `serve` sets 10, 0 plans once as scripted sessions do); drags in progress are
        only previewed and learn nothing."""
        self._drag_preview: PreviewReady | None = None
        self.autosave_path = None if autosave is None else Path(autosave)
        """Session file kept up to date after every edit and learning iteration (or None)."""
        self._autosaver = None
        self._lock = threading.RLock()
        self._preview: tuple[int, np.ndarray] | None = None
        self._session: Session | None = None
        self._unsubscribe: Callable[[], None] | None = None
        self._closed = False
        self.redraws = DrawScheduler(lambda dirty: self.painter.draw(dirty))

        _wslog.install()
        with _wslog.quiet_rich():  # viser's banner names its inner port, which refuses browsers
            self.server = viser.ViserServer(
                host="127.0.0.1", port=0, label="HyperGuider", verbose=False
            )
        secret = secrets.token_urlsafe(24)
        admit_gate_only(self.server, secret)
        try:
            self.gate = TokenGate(
                host,
                port,
                self.server.get_port(),
                None if no_token else (token or new_token()),
                secret=secret,
                tls=tls,
                origins=origins,
            )
        except BaseException:
            self.server.stop()
            raise
        self.notices = notices = Notices(
            self.server, self.request_redraw, lambda: self.switcher.switching
        )
        self.guard, self.report_error, self.notify = (
            notices.guard,
            notices.report_error,
            notices.notify,
        )
        self.clear_edit_error, self.notes = notices.clear_edit_error, notices.notes
        self.flush_notices = notices.flush
        self.server.scene.set_up_direction("+z")
        self.scene_layer = SceneLayer(self.server)
        self.map_layer = MapLayer(self.server)
        self.path_layer = PathLayer(self.server)
        self.preview_layer = PreviewLayer(self.server)
        self.passage_layer = PassageLayer(self.server)
        self.robot_layer = RobotLayer(self.server)
        self.edit_layer = EditLayer(
            self.server,
            EditHooks(
                session=lambda: self.session,
                edit_done=self.clear_edit_error,
                edit_failed=lambda message: self.report_error(message, notify=True),
                redraw=self.request_redraw,
            ),
        )
        self.actions = actions = OperatorActions(
            lambda: self.session,
            ActionLayers(
                self.map_layer,
                self.path_layer,
                self.passage_layer,
                self.robot_layer,
                self.edit_layer,
            ),
            self.request_redraw,
            self.notify,
            lambda: self.painter.lock,
        )
        # The actions are the app's own methods (the panel, hotkeys and tests call them so).
        self.set_layer, self.toggle_play, self.learn = (
            actions.set_layer,
            actions.toggle_play,
            actions.learn,
        )
        self.iterate, self.reset_weights = actions.iterate, actions.reset_weights
        self.undo, self.redo, self.add_box = actions.undo, actions.redo, actions.add_box
        self.resize_obstacle, self.turn_obstacle = actions.resize_obstacle, actions.turn_obstacle
        self.remove_obstacle, self.clear_obstacles = (
            actions.remove_obstacle,
            actions.clear_obstacles,
        )
        self.add_waypoint, self.remove_waypoint = actions.add_waypoint, actions.remove_waypoint
        self.controls = Controls(self)
        self.files = files = SessionFiles(
            lambda: self.session, self.server.scene.as_html, self.export_dir, self.request_redraw
        )
        # The file actions are the app's own (the panel, hotkeys and tests call them so).
        self.save, self.load, self.saved_sessions = files.save, files.load, files.saved_sessions
        self.screenshot, self.export_html = files.screenshot, files.export_html
        self.export_path = files.export_path
        self.painter = Painter(
            Layers(
                self.scene_layer,
                self.map_layer,
                self.path_layer,
                self.preview_layer,
                self.passage_layer,
                self.robot_layer,
                self.edit_layer,
            ),
            self.controls,
            PaintSources(
                session=lambda: self.session,
                preview=self.preview,
                drag_preview=self.drag_preview,
                notes=notices.notes,
                flush_notices=notices.flush,
                saved_sessions=self.saved_sessions,
                atomic=self.server.atomic,
            ),
        )
        self.simulation = Simulation(
            lambda: self.session, self.server, (self.controls.sim_progress,
            self.controls.sim_result), self.painter.lock, notices.notify, notices.report_error,
            self.request_redraw,
        )  # fmt: skip
        self.simulate = self.simulation.simulate  # the panel's button and tests call it so
        self.switcher = SessionSwitcher(
            lambda: self.session, self.install, self.report_error, self.request_redraw
        )
        self.robot_layer.on_frame = self._player_frame
        self.edit_layer.on_select = self.controls.show_selected
        if look == "report":
            from ._render import ROBOT_COLOR, apply_report_look

            apply_report_look(self.server)
            self.robot_layer.mesh_color = ROBOT_COLOR

        try:
            if session is None:
                saved = read_session_file(session_file) if session_file else None
                if saved is not None:
                    ref = saved.scene
                    scene = ref.builtin or (str(ref.path) if ref.path else ref.name)
                    robot = robot or saved.robot
                    voxel_size = voxel_size or saved.voxel_size
                session = Session(scene, robot, voxel_size=voxel_size)
            self.install(session)
            if session_file:
                resume_into(session, session_file, history=True)
        except BaseException:
            self.gate.close()
            self.server.stop()
            raise
        self.redraws.start()

    # ================================================================== basics
    @property
    def session(self) -> Session:
        with self._lock:
            return self._session

    @property
    def url(self) -> str:
        """The gate's URL with the token inside: the one link an operator needs."""
        return self.gate.url

    @property
    def sim_report(self):
        """The last finished replay's `SimReport` (None before the first)."""
        return self.simulation.report

    @property
    def draws(self) -> int:
        """Completed redraw passes (tests wait on it)."""
        return self.redraws.passes

    def close(self) -> bool:
        """Stop everything; True when the autosave file holds the last edit (or none is kept)."""
        with self._lock:
            if self._closed:
                return True
            self._closed = True
        self.redraws.close()
        self.edit_layer.close()
        self.robot_layer.close()
        if self._unsubscribe:
            self._unsubscribe()
        saved = self._autosaver.close() if self._autosaver is not None else True
        self.session.close()
        self.gate.close()
        self.server.stop()
        return saved

    def __enter__(self) -> OperatorApp:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ================================================================== previews, switching
    def preview(self) -> tuple[int, np.ndarray] | None:
        """(version, points) of the latest global plan of the iteration under way."""
        with self._lock:
            return self._preview

    def drag_preview(self) -> PreviewReady | None:
        """The newest preview of a gizmo drag (the global path for a pose not committed)."""
        with self._lock:
            return self._drag_preview

    def switch(
        self, scene=None, robot: str | None = None, voxel_size: float | None = None, *, wait=False
    ) -> threading.Thread:
        """Build a new Session (another scene, robot or voxel size) in the background and swap it
        in; the old one is closed. Errors keep the old session and are reported."""
        return self.switcher.switch(scene, robot, voxel_size, wait=wait)

    # ================================================================== session events
    def install(self, session: Session) -> None:
        """Show `session` from now on (the first one, or a switched-in one)."""
        with self._lock:
            if self._unsubscribe:
                self._unsubscribe()
            if self._autosaver is not None:
                self._autosaver.close()
            self._session = session
            session.learn_on_edit = self.learn_on_edit
            self._drag_preview = None
            if self.autosave_path is not None:
                self._autosaver = session.autosave(self.autosave_path, journal=True)
            self.painter.reset()
            self._preview = None
            self._unsubscribe = session.subscribe(lambda ev, s=session: self._on_event(s, ev))
        self.request_redraw(Redraw.ALL)
        pos, look = _export.default_camera(session.scene, _export.CAMERA_FOV)
        self.server.initial_camera.position = tuple(pos)
        self.server.initial_camera.look_at = tuple(look)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.server.initial_camera.fov = _export.CAMERA_FOV

    def request_redraw(self, flags: Redraw) -> None:
        """Ask the draw thread to redraw `flags` (any thread, returns at once)."""
        self.redraws.mark(flags)

    def _on_event(self, session: Session, ev: Event) -> None:
        """Planner thread: record what changed and return at once."""
        flags = Redraw.NONE
        with self._lock:
            if session is not self._session:
                return
            if isinstance(ev, EditApplied):
                flags = Redraw.STATE | Redraw.STATUS
                if ev.edit.changes_weights:
                    flags |= Redraw.WEIGHTS | Redraw.PLOTS
            elif isinstance(ev, StatusChanged):
                flags = Redraw.STATUS
            elif isinstance(ev, GlobalPathReady):
                self._preview = (ev.version, np.asarray(ev.points))
                flags = Redraw.PREVIEW
            elif isinstance(ev, LocalProgress):
                flags = Redraw.PROGRESS
            elif isinstance(ev, IterationFinished):
                flags = (
                    Redraw.RESULT | Redraw.WEIGHTS | Redraw.STANDABLE | Redraw.PLOTS | Redraw.STATUS
                )
            elif isinstance(ev, LearningFinished):
                n = len(ev.iterations)
                word = "converged" if ev.converged else "stopped without converging"
                self.notices.queue("Learning", f"{word} after {n} iteration(s)", "green")
                flags = Redraw.PLOTS | Redraw.NOTICES
            elif isinstance(ev, PlanningFailed):
                flags = Redraw.STATUS
                if not self.edit_layer.dragging:  # a rested pose mid-drag: the status says it
                    self.notices.queue("Planning failed", ev.message, "red")
                    flags |= Redraw.NOTICES
            elif isinstance(ev, PreviewReady):
                old = self._drag_preview
                if old is None or ev.seq > old.seq:
                    self._drag_preview = ev
                flags = Redraw.PREVIEW
            elif isinstance(ev, OperatorNotice):
                self.notices.queue("Note", ev.message, "yellow")
                flags = Redraw.NOTICES
        self.request_redraw(flags)

    def wait_drawn(self, timeout: float = 60.0) -> bool:
        """Block until the session is idle and its latest result (if any) is on show."""
        deadline = time.monotonic() + timeout
        if not self.session.wait(timeout):
            return False
        while time.monotonic() < deadline:
            snap = self.session.snapshot()
            shown = snap.result is None or snap.result is self.painter.drawn_result
            if (
                self.redraws.settled()
                and shown
                and self.edit_layer.flush(0.0)
                and self.session.wait(0)
            ):
                return True
            self.redraws.wait_change(0.05)
        return False

    def _player_frame(self, k: int) -> None:
        self.controls.frame.value = int(k)
