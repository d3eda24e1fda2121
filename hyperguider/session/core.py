"""The Session: the one owner of an operator's mutable state and of the planner thread.

Front ends (the viser app, the XR bridge), scripted tests and batch runners all drive a
Session the same way: call edit methods from any thread, subscribe to events, read
`snapshot()`. Every edit makes a new immutable `EditState`, cancels planning work that became
stale, and asks the planner thread for a new plan; a result is only ever published for the edit
state it was computed for, so a view never shows a mix of two.

This class is a facade over the rooms that do the work: `history.py` (edits, undo, redo),
`scheduler.py` (jobs, the planner thread, committed weights), `pipeline.py` (one job's
planning), `persist.py` (session files) and `autosave.py`.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HyperGuiderError, InvalidPoseError, SessionError
from ..mapping import ActionWeights, PositionWeights
from ..planning.global_planner import GlobalPlan
from ..planning.learning import LearningResult
from ..planning.local_planner import LocalPlannerParams
from ..planning.world import PlanningWorld
from ..planning.world_model import WorldModel
from ..preflight import check_urdf, looks_like_path
from ..robot import load_robot
from ..scene import Scene, load_scene
from .autosave import Autosaver
from .delta import delta
from .durable import JournaledEdits
from .edits import Edit, EditKind
from .events import EditApplied, EventHub, Subscriber
from .fileformat import JournalMark, SessionFile, weights_json
from .history import EditHistory
from .jobs import Status
from .persist import open_saved_scene, read_session_file, resume_into, save_session
from .scheduler import PlanResult, Scheduler
from .snapshot import SessionSnapshot
from .state import EditState, make_box, make_pose
from .validate import check_free


class Session(JournaledEdits):
    """A planning session on one scene and robot.

    Construction loads the scene and robot and builds the maps (seconds for a large scene);
    everything after that is incremental.
    """

    def __init__(
        self,
        scene: Scene | str | os.PathLike[str] = "stairs10",
        robot: str | None = None,
        *,
        voxel_size: float | None = None,
        params: LocalPlannerParams | None = None,
        autoplan: bool = True,
        max_iterations: int = 10,
        history_limit: int = 200,
    ) -> None:
        if voxel_size is not None and not (np.isfinite(voxel_size) and 0.005 <= voxel_size <= 1):
            raise SessionError(f"voxel_size must be between 0.005 and 1 m, got {voxel_size}")
        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        robot_ref = robot or self.scene.robot
        if isinstance(robot_ref, str) and looks_like_path(robot_ref):
            check_urdf(robot_ref)  # our one-line error, not urdfdom's C++ noise
        self.robot = load_robot(robot_ref)
        self.world = PlanningWorld(self.scene, self.robot, voxel_size)
        self.params = params or LocalPlannerParams()
        self.max_iterations = int(max_iterations)

        self._lock = threading.RLock()
        self._journal = None  # every accepted edit is appended here first (durable.py)
        self._refusing = ""  # why edits are refused ('' while they are accepted)
        self._events = EventHub()
        self._history = EditHistory(
            EditState(
                start=self.world.seat(self.scene.start), goal=self.world.seat(self.scene.goal)
            ),
            history_limit,
        )
        self._scheduler = Scheduler(
            self.world,
            self.params,
            self._events,
            self._lock,
            lambda: self._history.state,
            autoplan=autoplan,
        )
        if autoplan:
            self.plan()

    # ================================================================== reading
    @property
    def model(self) -> WorldModel:
        """The immutable half of the planning world (scene, robot, grid, base voxels, terrain
        prior, surface and ray queries): any thread may read it. What the obstacles change
        (standable cells with the boxes) comes with `snapshot()`; `world`, the mutable pair,
        belongs to the planner thread and planner-side code."""
        return self.world.model

    @property
    def autoplan(self) -> bool:
        """Whether every edit starts a background plan (one iteration that learns nothing)."""
        return self._scheduler.autoplan

    @autoplan.setter
    def autoplan(self, value: bool) -> None:
        self._scheduler.autoplan = bool(value)

    @property
    def learn_on_edit(self) -> int:
        """Learning iterations each committed edit starts (with autoplan); 0, the default,
        plans once and learns nothing (scripted sessions stay reproducible). Previews never
        learn."""
        return self._scheduler.learn_on_edit

    @learn_on_edit.setter
    def learn_on_edit(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
            raise SessionError(f"learn_on_edit must be a whole number >= 0, got {value!r}")
        with self._lock:
            self._scheduler.learn_on_edit = int(value)

    @property
    def state(self) -> EditState:
        with self._lock:
            return self._history.state

    @property
    def status(self) -> tuple[Status, str]:
        with self._lock:
            return self._scheduler.status

    @property
    def result(self) -> PlanResult | None:
        with self._lock:
            return self._scheduler.result

    @property
    def position_weights(self) -> PositionWeights:
        """A copy of the learned positional weights."""
        with self._lock:
            return self._scheduler.learned_pos.copy()

    @property
    def action_weights(self) -> ActionWeights:
        """A copy of the learned action weights."""
        with self._lock:
            return self._scheduler.learned_act.copy()

    def snapshot(self) -> SessionSnapshot:
        with self._lock:
            sch = self._scheduler
            return SessionSnapshot(
                state=self._history.state,
                status=sch.status[0],
                detail=sch.status[1],
                result=sch.result,
                history=tuple(sch.history),
                position_weights=sch.learned_pos.to_arrays(),
                action_weights=sch.learned_act.to_arrays(),
                standable=sch.standable,
                progress=sch.progress,
                undo=self._history.stacks()[0],
                redo=self._history.stacks()[1],
                journal=(
                    None
                    if self._journal is None
                    else JournalMark(self._journal.id, self._journal.seq)
                ),
            )

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call `callback(event)` for every event from now on; returns the unsubscribe function."""
        return self._events.subscribe(callback)

    # ================================================================== scene queries
    def scene_hit(self, origin, direction) -> np.ndarray | None:
        """Where a ray first meets the scene (a click, the camera's view centre), or None."""
        return self.model.scene_hit(origin, direction)

    def ground_below(self, xy) -> float:
        """Height of the highest scene surface below (x, y); the scene's floor when none."""
        return self.model.ground_below(xy)

    # ================================================================== persistence
    def save(self, path: str | os.PathLike[str], *, meta: dict[str, Any] | None = None) -> None:
        """Write the session to one file, atomically (format: docs/sessions.md)."""
        save_session(self, path, meta=meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str] | SessionFile, **kwargs: Any) -> Session:
        """A new Session resumed from a session file."""
        return load_session(path, **kwargs)

    def autosave(self, path: str | os.PathLike[str], **kwargs: Any) -> Autosaver:
        """Keep `path` up to date after edits and iterations; returns the Autosaver (close it)."""
        return Autosaver(self, path, **kwargs)

    def export(self, path: str | os.PathLike[str], **kwargs: Any) -> Path:
        """Write the latest completed plan: .json (hyperguider-path), .mcap (Foxglove) or a
        ROS 2 bag folder; options as `hyperguider.export.export_plan` (format, speed, storage)."""
        from ..export import export_session

        return export_session(self, path, **kwargs)

    def simulate(self, **kwargs: Any):
        """Replay the latest completed plan in MuJoCo physics (the `sim` extra) and return its
        `SimReport`; options as `hyperguider.sim.simulate_plan` (speed, video, progress). Runs
        in the caller's thread: front ends call it off their event loop."""
        from ..export import plan_export
        from ..sim import simulate_plan

        return simulate_plan(plan_export(self), **kwargs)

    # ================================================================== edits
    def _apply(
        self, edit: Edit | Callable[[], Edit], make: Callable[[EditState], EditState]
    ) -> EditState:
        """Build the next edit state from the current one, journal it, publish it, replan.

        `edit` is a callable when the record names an id that `make` creates (add_*)."""
        with self._lock:
            self._check_open()
            mark, old = self._history.mark(), self._history.state
            new = self._history.apply(make)
            if new is None:
                return self._history.state
            done = edit if isinstance(edit, Edit) else edit()
            if self._journal is not None:
                self._record(mark, {"op": "edit", "what": done.text, "delta": delta(old, new)})
            self._scheduler.state_changed()
        self._events.emit(EditApplied(new.version, done))
        return new

    def _preview(self, what: str, make: Callable[[EditState], EditState], focus) -> int:
        """Plan the global path for an edit without making it (a drag in progress): no new
        edit state, no history entry, no learning; the answer is a `PreviewReady` event, and
        a failure is said there quietly. Returns the preview's sequence number."""
        with self._lock:
            self._scheduler.ensure_open()
            try:
                proposed = make(self._history.state)
            except (SessionError, InvalidPoseError) as exc:  # e.g. the box was deleted meanwhile
                return self._scheduler.preview_failed(what, str(exc), focus)
            return self._scheduler.preview(proposed, what, focus)

    def _edit(
        self, edit: Edit, make: Callable[[EditState], EditState], focus, preview: bool
    ) -> None:
        """Commit the edit `make` (or, `preview`, only preview it). `make` reads what it keeps
        from the state it is given, under the lock that applies it, so two clients editing
        the same thing at once (a desktop move, an XR resize) never lose one another's change."""
        if preview:
            self._preview(edit.text, make, focus)
        else:
            self._apply(edit, make)

    def _free_pose(self, position, yaw, name: str, state: EditState, default_yaw: float):
        """A start/goal/waypoint pose from client input, checked against `state`'s boxes."""
        pose = make_pose(position, yaw, what=name, default_yaw=default_yaw)
        check_free(self.model, pose, name, state)
        return pose

    def set_start(self, position, yaw: float | None = None, *, preview: bool = False) -> None:
        """Move the start pose (yaw in radians; None keeps the current one). `preview`: only
        plan the global path for it (a drag in progress; see `_preview`)."""
        focus = make_pose(position, yaw, what="start").xyz  # bad input raises here, at once

        def make(s: EditState) -> EditState:
            return replace(s, start=self._free_pose(position, yaw, "start", s, s.start.yaw))

        self._edit(Edit(EditKind.SET_START), make, focus, preview)

    def set_goal(self, position, yaw: float | None = None, *, preview: bool = False) -> None:
        """Move the goal pose (yaw in radians; None keeps the current one). `preview`: only
        plan the global path for it (a drag in progress)."""
        focus = make_pose(position, yaw, what="goal").xyz

        def make(s: EditState) -> EditState:
            return replace(s, goal=self._free_pose(position, yaw, "goal", s, s.goal.yaw))

        self._edit(Edit(EditKind.SET_GOAL), make, focus, preview)

    def add_obstacle(self, center, size, yaw: float = 0.0) -> int:
        """Add a virtual obstacle box and return its id."""
        box = make_box(center, size, yaw)
        holder: list[int] = []

        def make(s: EditState) -> EditState:
            new, oid = s.with_obstacle(box)
            holder.append(oid)
            return new

        self._apply(lambda: Edit(EditKind.ADD_OBSTACLE, obstacle=holder[0]), make)
        return holder[0]

    def move_obstacle(
        self, obstacle_id: int, center, yaw: float | None = None, *, preview: bool = False
    ) -> None:
        """Move (and optionally turn) an obstacle box, keeping its size; `preview`: only plan
        the global path with it there (a drag in progress)."""
        self.state.obstacle(obstacle_id)  # an unknown id is an error, previewed or not
        focus = make_pose(center, yaw, what="obstacle").xyz

        def make(s: EditState) -> EditState:
            old = s.obstacle(obstacle_id)
            box = make_box(center, old.size, old.yaw if yaw is None else yaw)
            return s.with_obstacle_replaced(obstacle_id, box)

        self._edit(Edit(EditKind.MOVE_OBSTACLE, obstacle=obstacle_id), make, focus, preview)

    def resize_obstacle(self, obstacle_id: int, size) -> None:
        """Give an obstacle box a new size, keeping its centre and heading."""

        def make(s: EditState) -> EditState:
            old = s.obstacle(obstacle_id)
            return s.with_obstacle_replaced(obstacle_id, make_box(old.center, size, old.yaw))

        self._apply(Edit(EditKind.RESIZE_OBSTACLE, obstacle=obstacle_id), make)

    def remove_obstacle(self, obstacle_id: int) -> None:
        self._apply(
            Edit(EditKind.REMOVE_OBSTACLE, obstacle=obstacle_id),
            lambda s: s.without_obstacle(obstacle_id),
        )

    def clear_obstacles(self) -> None:
        self._apply(Edit(EditKind.CLEAR_OBSTACLES), lambda s: replace(s, obstacles=()))

    def add_waypoint(self, position, index: int | None = None) -> int:
        """Add a point the global path must pass (inserted at `index`, default last); its id."""
        holder: list[int] = []

        def make(s: EditState) -> EditState:
            new, wid = s.with_waypoint(self._free_pose(position, 0.0, "waypoint", s, 0.0), index)
            holder.append(wid)
            return new

        self._apply(lambda: Edit(EditKind.ADD_WAYPOINT, waypoint=holder[0]), make)
        return holder[0]

    def move_waypoint(self, waypoint_id: int, position, *, preview: bool = False) -> None:
        """Move a waypoint; `preview`: only plan the global path through it there."""
        self.state.waypoint(waypoint_id)
        focus = make_pose(position, 0.0, what="waypoint").xyz

        def make(s: EditState) -> EditState:
            pose = self._free_pose(position, 0.0, "waypoint", s, 0.0)
            return s.with_waypoint_moved(waypoint_id, pose)

        self._edit(Edit(EditKind.MOVE_WAYPOINT, waypoint=waypoint_id), make, focus, preview)

    def remove_waypoint(self, waypoint_id: int) -> None:
        self._apply(
            Edit(EditKind.REMOVE_WAYPOINT, waypoint=waypoint_id),
            lambda s: s.without_waypoint(waypoint_id),
        )

    def clear_waypoints(self) -> None:
        self._apply(Edit(EditKind.CLEAR_WAYPOINTS), lambda s: replace(s, waypoints=()))

    def import_waypoints(self, path: str | os.PathLike[str]) -> int:
        """Take the route from a Nav2 waypoint YAML (docs/formats.md): its last pose becomes
        the goal, the others the waypoints, in order, in one undoable edit; returns the number
        of waypoints. A bad file or a pose in geometry changes nothing."""
        from ..export.nav2 import read_nav2_waypoints

        poses = read_nav2_waypoints(path)
        route = [make_pose(p.position, 0.0, what="waypoint") for p in poses[:-1]]
        goal = make_pose(poses[-1].position, poses[-1].yaw, what="goal")

        def make(s: EditState) -> EditState:
            for i, pose in enumerate(route):
                check_free(self.model, pose, f"waypoint {i + 1} of {path}", s)
            check_free(self.model, goal, f"goal (last pose) of {path}", s)
            new = replace(s, waypoints=(), goal=goal)
            for pose in route:
                new, _ = new.with_waypoint(pose)
            return new

        self._apply(Edit(EditKind.IMPORT_WAYPOINTS), make)
        return len(route)

    def undo(self) -> bool:
        """Go back one edit; False when there is nothing to undo."""
        return self._step(EditKind.UNDO)

    def redo(self) -> bool:
        """Go forward one undone edit; False when there is nothing to redo."""
        return self._step(EditKind.REDO)

    def _step(self, what: EditKind) -> bool:
        with self._lock:
            self._check_open()
            mark = self._history.mark()
            new = self._history.undo() if what is EditKind.UNDO else self._history.redo()
            if new is None:
                return False
            if self._journal is not None:
                self._record(mark, {"op": what.value})
            self._scheduler.state_changed()
        self._events.emit(EditApplied(new.version, Edit(what)))
        return True

    def restore(self, state: EditState, what: EditKind = EditKind.RESTORE) -> None:
        """Replace the whole edit state (session load); undoable."""
        if not isinstance(state, EditState):
            raise SessionError(f"restore needs an EditState, got {type(state).__name__}")
        self._apply(Edit(EditKind(what)), lambda s: replace(state, version=s.version))

    def reset_weights(self) -> None:
        """Forget every learned weight (terrain priors stay) and replan."""
        self._replace_weights(
            PositionWeights(), ActionWeights(), EditKind.RESET_WEIGHTS, clear=True
        )

    def set_weights(self, position: PositionWeights, action: ActionWeights) -> None:
        """Replace the learned weights (session load) and replan."""
        if not isinstance(position, PositionWeights) or not isinstance(action, ActionWeights):
            raise SessionError(
                "set_weights needs PositionWeights and ActionWeights, got "
                f"{type(position).__name__} and {type(action).__name__}"
            )
        self._replace_weights(position, action, EditKind.SET_WEIGHTS)

    def _replace_weights(
        self,
        position: PositionWeights,
        action: ActionWeights,
        what: EditKind,
        *,
        clear: bool = False,
    ) -> None:
        with self._lock:
            self._check_open()
            if self._journal is not None:
                record: dict[str, Any] = {"op": "weights", "what": what.value}
                if not clear:
                    record["position"] = weights_json(position)
                    record["action"] = weights_json(action)
                self._record(None, record)
            if clear:
                self._scheduler.history.clear()
            self._scheduler.replace_weights(position, action)
            version = self._history.state.version
        self._events.emit(EditApplied(version, Edit(what)))

    # ================================================================== planning requests
    def plan(self) -> None:
        """Ask for one planning iteration (global + local) on the current state. It shows its
        path but commits no weights: only `learn` and `iterate` learn."""
        self._scheduler.plan()

    def plan_global(self) -> GlobalPlan:
        """The global A* path alone (paper IV.A) on the current state and learned weights,
        computed on the planner thread that owns the maps; waits for it."""
        ticket = self._scheduler.plan_global()
        ticket.done.wait()
        if ticket.error is not None:
            raise ticket.error
        if not isinstance(ticket.result, GlobalPlan):
            raise SessionError("the global plan was replaced by a newer request")
        return ticket.result

    def learn(
        self, max_iterations: int | None = None, *, wait: bool = True
    ) -> LearningResult | None:
        """Iterate planning with the accumulated weights until the path length stops changing.

        Each completed iteration commits its weights; a cancelled one leaves none. Blocks until
        done when `wait` (edits from other threads during the run restart the remaining
        iterations on the new state); raises the planning error if it failed.
        """
        if max_iterations is None:
            n = self.max_iterations
        elif isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer):
            raise SessionError(f"max_iterations must be an integer, got {max_iterations!r}")
        else:
            n = int(max_iterations)
        if n < 1:
            raise SessionError(f"max_iterations must be at least 1, got {max_iterations}")
        ticket = self._scheduler.learn(n)
        if not wait:
            return None
        ticket.done.wait()
        if ticket.error is not None:
            raise ticket.error
        return ticket.result

    def iterate(self) -> LearningResult:
        """Run exactly one learning iteration and wait for it."""
        return self.learn(1)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the planner is idle; False on timeout."""
        return self._scheduler.wait(timeout)

    def close(self) -> None:
        """Stop the planner thread (idempotent)."""
        self._scheduler.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def load_session(
    path: str | os.PathLike[str] | SessionFile,
    *,
    session_factory: Callable[[SessionFile], Session] | None = None,
    autoplan: bool = False,
) -> Session:
    """A new Session resumed from a session file.

    The scene comes from the file's scene reference (built-in name or TOML path), the robot and
    voxel size from the file; `session_factory(file)` replaces that step (e.g. for scenes built
    in memory). The file's edit state and weights are then restored (`resume_into`). Planning
    starts only when `autoplan` (the caller usually plans or learns next).
    """
    file = path if isinstance(path, SessionFile) else read_session_file(Path(path))
    if session_factory is not None:
        session = session_factory(file)
    else:
        try:
            scene = open_saved_scene(file)
            session = Session(scene, file.robot, voxel_size=file.voxel_size, autoplan=False)
        except SessionError:
            raise
        except HyperGuiderError as exc:
            raise SessionError(f"{file.path}: cannot open the saved session: {exc}") from exc
    try:
        resume_into(session, file, history=True)
        session.autoplan = autoplan
        if autoplan:
            session.plan()
    except BaseException:
        session.close()  # never handed out, so nobody else would close it
        raise
    return session


__all__ = ["PlanResult", "Session", "SessionSnapshot", "Status", "load_session"]
