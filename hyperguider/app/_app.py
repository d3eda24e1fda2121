"""The operator app: one viser server, one Session (swapped when the operator picks another
scene, robot or voxel size), the drawn layers and the controls.

Threads: session events arrive on the planner thread and only mark layers dirty; one draw
thread redraws from `session.snapshot()`, so a view never mixes two results; gizmo drags go
through the edit pump; GUI callbacks run on viser's pool and only call session edits."""

from __future__ import annotations

import functools
import logging
import threading
import time
from pathlib import Path

import numpy as np
import viser

from ..errors import HyperGuiderError, SessionError
from ..session import (
    EditApplied,
    GlobalPathReady,
    IterationFinished,
    LearningFinished,
    LocalProgress,
    PlanningFailed,
    Session,
    StatusChanged,
)
from ..session.persist import read_session_file, resume_into, save_session
from . import _export
from ._controls import Controls
from ._edit_layer import EditLayer, finite_vector
from ._map_layer import MapLayer
from ._path_layer import PathLayer
from ._robot_layer import RobotLayer
from ._scene_layer import SceneLayer

SESSION_SUFFIX = ".hgsession"
"""Saved sessions in the export folder end so (one file each, see docs/sessions.md)."""

log = logging.getLogger(__name__)

_ALL = ("scene", "state", "result", "weights", "standable", "status", "plots", "saved")


class OperatorApp:
    """The viser front end of one Session. `close()` stops it (also on `with`)."""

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
    ) -> None:
        self.export_dir = Path(export_dir)
        self.autosave_path = None if autosave is None else Path(autosave)
        """Session file kept up to date after every edit and learning iteration (or None)."""
        self._autosaver = None
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._dirty: set[str] = set()
        self._drawing = False
        self._closed = False
        self._notices: list[tuple[str, str, str]] = []
        self._preview: tuple[int, np.ndarray] | None = None
        self._progress: tuple[int, int, int] | None = None
        self._edit_error = ""
        self._drawn_result = None
        self._session: Session | None = None
        self._unsubscribe = None
        self._switching = False
        self.draws = 0
        """Completed redraw passes (tests wait on it)."""

        self.server = viser.ViserServer(host=host, port=port, label="HyperGuider", verbose=False)
        self.server.scene.set_up_direction("+z")
        self.scene_layer = SceneLayer(self.server)
        self.map_layer = MapLayer(self.server)
        self.path_layer = PathLayer(self.server)
        self.robot_layer = RobotLayer(self.server)
        self.edit_layer = EditLayer(self.server, self)
        self.controls = Controls(self)
        self.robot_layer.on_frame = self._player_frame
        self.edit_layer.on_select = self.controls.show_selected

        try:
            if session is None:
                saved = read_session_file(session_file) if session_file else None
                if saved is not None:
                    ref = saved.scene
                    scene = ref.builtin or (str(ref.path) if ref.path else ref.name)
                    robot = robot or saved.robot
                    voxel_size = voxel_size or saved.voxel_size
                session = Session(scene, robot, voxel_size=voxel_size)
            self._install(session)
            if session_file:
                resume_into(session, session_file)
        except BaseException:
            self.server.stop()
            raise
        self._thread = threading.Thread(
            target=self._draw_loop, name="hyperguider-draw", daemon=True
        )
        self._thread.start()

    # ================================================================== basics
    @property
    def session(self) -> Session:
        with self._lock:
            return self._session

    @property
    def url(self) -> str:
        host = self.server.get_host()
        host = "127.0.0.1" if host in ("0.0.0.0", "") else host
        return f"http://{host}:{self.server.get_port()}"

    def close(self) -> None:
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        self.edit_layer.close()
        self.robot_layer.close()
        if self._unsubscribe:
            self._unsubscribe()
        if self._autosaver is not None:
            self._autosaver.close()
        self._thread.join(timeout=5)
        self.session.close()
        self.server.stop()

    def __enter__(self) -> OperatorApp:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ================================================================== errors, notices
    def guard(self, what: str, fn):
        """Wrap a GUI callback: a HyperGuiderError becomes a notification (to the client that
        clicked) and the status line; anything else is logged; nothing escapes to viser."""

        @functools.wraps(fn)
        def run(event):
            try:
                return fn(event)
            except HyperGuiderError as exc:
                self.report_error(
                    f"{what}: {exc}", notify=True, client=getattr(event, "client", None)
                )
            except Exception as exc:
                log.exception("GUI callback %s failed", what)
                self.report_error(
                    f"{what}: internal error {type(exc).__name__}: {exc}", notify=True
                )

        return run

    def report_error(self, message: str, *, notify: bool = True, client=None) -> None:
        with self._cond:
            self._edit_error = message
            if notify:
                self._notices.append(("Error", message, "red", client))
            self._mark("status")

    def clear_edit_error(self) -> None:
        with self._cond:
            if self._edit_error:
                self._edit_error = ""
                self._mark("status")

    def notify(self, title: str, body: str, *, client=None, color: str = "blue") -> None:
        with self._cond:
            self._notices.append((title, body, color, client))
            self._mark("notices")

    def _flush_notices(self) -> None:
        with self._cond:
            notices, self._notices = self._notices, []
        for title, body, color, client in notices:
            targets = [client] if client is not None else list(self.server.get_clients().values())
            for c in targets:
                try:
                    c.add_notification(title, body, auto_close_seconds=8.0, color=color)
                except Exception:  # a client that just left
                    log.debug("notification to a gone client dropped", exc_info=True)

    # ================================================================== session events
    def _install(self, session: Session) -> None:
        with self._cond:
            if self._unsubscribe:
                self._unsubscribe()
            if self._autosaver is not None:
                self._autosaver.close()
            self._session = session
            if self.autosave_path is not None:
                self._autosaver = session.autosave(self.autosave_path)
            self._drawn_result = None
            self._preview = None
            self._progress = None
            self._unsubscribe = session.subscribe(lambda ev, s=session: self._on_event(s, ev))
            self._mark(*_ALL)
        pos, look = _export.default_camera(session.scene, _export.CAMERA_FOV)
        self.server.initial_camera.position = tuple(pos)
        self.server.initial_camera.look_at = tuple(look)
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        self.server.initial_camera.fov = _export.CAMERA_FOV

    def _mark(self, *what: str) -> None:
        with self._cond:
            self._dirty.update(what)
            self._cond.notify_all()

    def request_redraw(self, *what: str) -> None:
        self._mark(*what)

    def _on_event(self, session: Session, ev) -> None:
        """Planner thread: record what changed and return at once."""
        with self._cond:
            if session is not self._session:
                return
            if isinstance(ev, EditApplied):
                self._mark("state", "status")
                if ev.what in ("reset_weights", "set_weights"):
                    self._mark("weights", "plots")
            elif isinstance(ev, StatusChanged):
                self._mark("status")
            elif isinstance(ev, GlobalPathReady):
                self._preview = (ev.version, np.asarray(ev.points))
                self._mark("preview")
            elif isinstance(ev, LocalProgress):
                self._progress = (ev.version, ev.states, ev.requests)
                self._mark("progress")
            elif isinstance(ev, IterationFinished):
                self._mark("result", "weights", "standable", "plots", "status")
            elif isinstance(ev, LearningFinished):
                n = len(ev.iterations)
                word = "converged" if ev.converged else "stopped without converging"
                self._notices.append(("Learning", f"{word} after {n} iteration(s)", "green", None))
                self._mark("plots", "notices")
            elif isinstance(ev, PlanningFailed):
                self._notices.append(("Planning failed", ev.message, "red", None))
                self._mark("status", "notices")

    # ================================================================== drawing
    def _draw_loop(self) -> None:
        while True:
            with self._cond:
                while not self._dirty and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
            time.sleep(0.03)  # coalesce bursts of events into one redraw
            with self._cond:
                dirty, self._dirty = self._dirty, set()
                self._drawing = True
            try:
                self._draw(dirty)
            except Exception:
                log.exception("redraw failed")
            finally:
                with self._cond:
                    self._drawing = False
                    self.draws += 1
                    self._cond.notify_all()

    def _draw(self, dirty: set[str]) -> None:
        session = self.session
        world = session.world
        snap = session.snapshot()
        if "scene" in dirty:
            self.path_layer.clear()
            self.map_layer.clear()
            self.edit_layer.clear()
            self.scene_layer.draw(session.scene)
            self.robot_layer.load(session.robot, snap.state.start)
            self.controls.terrain_legend.content = self.scene_layer.legend(session.scene)
            self.controls.show_session(session)
            self._draw_lazy_maps(world, snap)
            dirty |= {"state", "weights", "result", "plots", "status"}
        if "state" in dirty:
            self.edit_layer.sync(snap.state, world.voxel_size)
            self.controls.show_state(snap.state)
            if self.map_layer.show["voxels"]:
                self.map_layer.draw_obstacle_voxels(world, snap.state.obstacles)
        if "layers" in dirty:
            self._draw_lazy_maps(world, snap)
        if "result" in dirty:
            self._draw_result(snap)
        if "preview" in dirty:
            with self._lock:
                preview = self._preview
            busy = snap.status in ("planning", "learning")
            if preview is not None and preview[0] == snap.state.version and busy:
                self.path_layer.draw_preview(preview[1], world.voxel_size)
        if "weights" in dirty:
            self.controls.weight_legend.content = self.map_layer.draw_weights(
                world, snap.position_weights
            )
            self.controls.action_legend.content = self.map_layer.draw_actions(
                world, snap.action_weights
            )
        if "standable" in dirty and self.map_layer.show["standable"]:
            self.map_layer.draw_standable(world)
        if "plots" in dirty:
            self.controls.plots.update(snap.history)
        if dirty & {"status", "progress", "result"}:
            self._draw_status(snap)
        if "saved" in dirty:
            self.controls.show_saved(self.saved_sessions())
        self._flush_notices()

    def _draw_lazy_maps(self, world, snap) -> None:
        """Voxels and standable cells are drawn only once the operator turns them on."""
        if self.map_layer.show["voxels"]:
            if "voxels" not in self.map_layer.handles:
                self.map_layer.draw_voxels(world, world.scene)
            self.map_layer.draw_obstacle_voxels(world, snap.state.obstacles)
        if self.map_layer.show["standable"] and "standable" not in self.map_layer.handles:
            self.map_layer.draw_standable(world)

    def _draw_result(self, snap) -> None:
        result = snap.result
        # Only a result of the edit state on show is drawn; until then the last one stays.
        if result is None or result.version != snap.state.version or result is self._drawn_result:
            return
        with self.server.atomic():
            self.path_layer.draw_result(result, self.session.world.spec)
            self.robot_layer.set_states(result.states)
            self.controls.set_frames(len(result.states))
        self._drawn_result = result

    def _draw_status(self, snap) -> None:
        with self._lock:
            error = self._edit_error
            progress = self._progress
            switching = self._switching
        status, detail = snap.status, snap.detail
        if switching:
            text = "**loading** a new scene…"
        elif status == "error":
            text = f"**error**: {detail}"
        elif status == "learning":
            text = f"**learning** – {detail or 'iteration 1'}"
        elif status == "planning":
            text = "**planning**…"
        else:
            text = "**idle**"
        if error and status != "error":
            text += f"  \n⚠ {error}"
        self.controls.status.content = text
        busy = status in ("planning", "learning") or switching
        self.controls.progress.visible = busy
        if busy:
            value = 0.0
            if progress is not None and progress[0] == snap.state.version:
                total = max(1.0, len(self.path_layer.global_points) * 2.5)
                value = min(95.0, 100.0 * progress[1] / total)
            if status == "learning" and detail.startswith("iteration"):
                try:
                    k = int(detail.split()[1])
                    n = max(1, self.controls.max_iter.value)
                    value = min(99.0, 100.0 * (k - 1 + value / 100.0) / n)
                except (ValueError, IndexError):
                    pass
            self.controls.progress.value = float(np.clip(value, 0.0, 100.0))
        result = snap.result
        if result is not None:
            st = result.stats
            self.controls.summary.content = (
                f"iteration {st.index}: {st.path_states} states, {st.path_length_m:.2f} m, "
                f"{st.requests} requests, {st.time_s:.2f} s"
                + ("" if st.reached_goal else f" — goal not reached ({st.partial_reason})")
            )

    def wait_drawn(self, timeout: float = 60.0) -> bool:
        """Block until the session is idle and its latest result (if any) is on show."""
        deadline = time.monotonic() + timeout
        if not self.session.wait(timeout):
            return False
        while time.monotonic() < deadline:
            with self._cond:
                snap = self.session.snapshot()
                settled = not self._dirty and not self._drawing
                shown = snap.result is None or snap.result is self._drawn_result
                if settled and shown and self.edit_layer.pump.flush(0.0) and self.session.wait(0):
                    return True
                self._cond.wait(0.05)
        return False

    # ================================================================== operator actions
    def set_layer(self, key: str, visible: bool) -> None:
        if key in ("voxels", "standable", "weights", "actions"):
            self.map_layer.set_visible(key, visible)
            if key == "voxels":
                self.map_layer.set_visible("voxels_obstacles", visible)
            self._mark("layers")
        elif key == "prior":
            self.map_layer.include_prior = bool(visible)
            self._mark("weights")
        elif key in ("global", "local", "footholds"):
            self.path_layer.set_visible(key, visible)
            if key == "local":
                self.path_layer.set_visible("local_poses", visible)
        elif key == "robot":
            self.robot_layer.set_visible(visible)
        else:
            raise SessionError(f"unknown layer {key!r}")

    def learn(self, max_iterations: int = 10) -> None:
        self.session.learn(int(max_iterations), wait=False)

    def iterate(self) -> None:
        self.session.learn(1, wait=False)

    def reset_weights(self) -> None:
        self.session.reset_weights()

    def undo(self) -> bool:
        return self.session.undo()

    def redo(self) -> bool:
        return self.session.redo()

    def clear_obstacles(self) -> None:
        self.session.clear_obstacles()

    def _ground_below(self, xy, top: float) -> float | None:
        mesh = self.session.world.mesh
        hits, _, _ = mesh.ray.intersects_location([[xy[0], xy[1], top]], [[0.0, 0.0, -1.0]])
        return float(hits[:, 2].max()) if len(hits) else None

    def _in_front_of_camera(self, client) -> np.ndarray:
        """Where the client's view centre ray meets the scene (else its look-at point)."""
        session = self.session
        if client is not None:
            try:
                cam = client.camera
                origin = finite_vector(cam.position, 3, "camera position")
                look = finite_vector(cam.look_at, 3, "camera look-at")
            except (AssertionError, SessionError):
                client = None
        if client is not None:
            d = look - origin
            n = float(np.linalg.norm(d))
            if n > 1e-6:
                hits, _, _ = session.world.mesh.ray.intersects_location([origin], [d / n])
                if len(hits):
                    return hits[np.argmin(np.linalg.norm(hits - origin, axis=1))]
            xy = look[:2]
        else:
            st = session.state
            xy = (np.asarray(st.start.position[:2]) + np.asarray(st.goal.position[:2])) / 2
        lo, hi = session.scene.bounds()
        z = self._ground_below(xy, hi[2] + 1.0)
        return np.array([xy[0], xy[1], lo[2] if z is None else z])

    def add_box(self, center=None, size=(0.3, 0.3, 0.3), yaw: float = 0.0, *, client=None) -> int:
        """A virtual obstacle box; without a centre it is put on the ground in front of the
        client's camera (or between start and goal); returns its id."""
        size = finite_vector(size, 3, "box size")
        if center is None:
            ground = self._in_front_of_camera(client)
            center = ground + np.array([0.0, 0.0, size[2] / 2 + 1e-3])
        oid = self.session.add_obstacle(finite_vector(center, 3, "box centre"), size, float(yaw))
        self.edit_layer.selected = oid
        self.notify(
            "Box added", f"box #{oid}: drag its gizmo, resize it in the panel", client=client
        )
        return oid

    def resize_obstacle(self, oid: int, size) -> None:
        self.session.resize_obstacle(int(oid), finite_vector(size, 3, "box size"))

    def turn_obstacle(self, oid: int, yaw: float) -> None:
        box = self.session.state.obstacle(int(oid))
        self.session.move_obstacle(int(oid), box.center, float(finite_vector([yaw], 1, "yaw")[0]))

    def remove_obstacle(self, oid: int) -> None:
        self.session.remove_obstacle(int(oid))

    def add_waypoint(self, position=None, *, client=None) -> int:
        """A point the path must pass; by default the middle of the global path on show."""
        if position is None:
            pts = self.path_layer.global_points
            if len(pts):
                position = pts[len(pts) // 2]
            else:
                st = self.session.state
                position = (np.asarray(st.start.position) + np.asarray(st.goal.position)) / 2
        return self.session.add_waypoint(finite_vector(position, 3, "waypoint"))

    def remove_waypoint(self, wid: int) -> None:
        self.session.remove_waypoint(int(wid))

    def toggle_play(self) -> bool:
        self.robot_layer.playing = not self.robot_layer.playing
        return self.robot_layer.playing

    def _player_frame(self, k: int) -> None:
        self.controls.frame.value = int(k)

    def switch(
        self,
        scene=None,
        robot: str | None = None,
        voxel_size: float | None = None,
        *,
        wait: bool = False,
    ):
        """Build a new Session (another scene, robot or voxel size) in the background and swap it
        in; the old one is closed. Errors keep the old session and are reported."""
        old = self.session
        scene = scene or old.scene.name
        if voxel_size is not None:
            voxel_size = float(finite_vector([voxel_size], 1, "voxel size")[0])
        with self._cond:
            if self._switching:
                raise SessionError("a scene is already being loaded")
            self._switching = True
            self._mark("status")

        def build() -> None:
            try:
                new = Session(scene, robot, voxel_size=voxel_size)
            except HyperGuiderError as exc:
                self.report_error(f"switch: {exc}")
                return
            except Exception as exc:
                log.exception("switching scene failed")
                self.report_error(f"switch: internal error {exc}")
                return
            finally:
                with self._cond:
                    self._switching = False
                    self._mark("status")
            self._install(new)
            old.close()

        t = threading.Thread(target=build, name="hyperguider-switch", daemon=True)
        t.start()
        if wait:
            t.join()
        return t

    # ================================================================== save, load, export
    def saved_sessions(self) -> list[str]:
        if not self.export_dir.is_dir():
            return []
        return sorted(p.name for p in self.export_dir.glob(f"*{SESSION_SUFFIX}"))

    def _stamp(self) -> str:
        return time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time() * 1000) % 1000:03d}"

    def save(self, name: str | None = None) -> Path:
        """Save the session (state, weights, last result) atomically into
        export_dir/<name>.hgsession (format: docs/sessions.md); returns the file."""
        stem = name or f"session-{self.session.scene.name}-{self._stamp()}"
        path = self.export_dir / f"{stem}{SESSION_SUFFIX}"
        self.export_dir.mkdir(parents=True, exist_ok=True)
        save_session(self.session, path)
        self._mark("saved")
        return path

    def load(self, path: str | Path) -> None:
        path = Path(path).resolve()
        root = self.export_dir.resolve()
        if root not in path.parents and path != root:
            raise SessionError(f"{path}: sessions load only from the export folder {root}")
        resume_into(self.session, path)

    def _offer(self, client, path: Path) -> None:
        """Send a written file to the client that asked for it (a download link)."""
        if client is not None:
            client.send_file_download(path.name, path.read_bytes())

    def screenshot(self, client, width: int | None = None, height: int | None = None) -> Path:
        """PNG of `client`'s own view into export_dir, offered as a download (blocks)."""
        if client is None:
            raise SessionError("a screenshot needs a connected browser")
        cam = client.camera
        w = int(width or cam.image_width or 1280)
        h = int(height or cam.image_height or 720)
        img = client.get_render(height=h, width=w, transport_format="png", timeout=60.0)
        path = _export.write_png(img, self.export_dir / f"screenshot-{self._stamp()}.png")
        self._offer(client, path)
        return path

    def export_html(self, client=None) -> Path:
        path = self.export_dir / f"scene-{self.session.scene.name}-{self._stamp()}.html"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.server.scene.as_html())
        self._offer(client, path)
        return path

    def export_path(self, client=None, suffix: str = ".json") -> Path:
        """The latest plan into export_dir: .json (hyperguider-path) or .mcap (Foxglove)."""
        session = self.session
        name = f"path-{session.scene.name}-{self._stamp()}{suffix}"
        path = session.export(self.export_dir / name)
        self._offer(client, path)
        return path
