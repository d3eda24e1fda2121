"""The Session: the one owner of an operator's mutable state and of the planner thread.

Front ends (the viser app, the XR bridge), scripted tests and batch runners all drive a
Session the same way: call one edit method per verb from any thread, subscribe to events, read
`model` and `snapshot()`. Every edit makes a new immutable `EditState` (verbs.py says what each
verb does to it), applied under one lock by the `edits` group (durable.py: journal, refusal,
replay); the `Scheduler` (scheduler.py) cancels stale work and publishes results only for the
edit state they were computed for, so a view never shows a mix of two. Session files: persist.py.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import HyperGuiderError, SessionError
from ..mapping import ActionWeights, PositionWeights
from ..planning.global_planner import GlobalPlan
from ..planning.learning import LearningResult
from ..planning.local_planner import LocalPlannerParams
from ..planning.world import PlanningWorld
from ..planning.world_model import WorldModel
from ..preflight import check_urdf, looks_like_path
from ..robot import load_robot
from ..scene import Scene, load_scene
from . import verbs
from .autosave import Autosaver
from .durable import EditLog, Make
from .edits import Edit, EditKind
from .events import EventHub, Subscriber
from .fileformat import SessionFile
from .history import EditHistory
from .moved import Moved, snapshot_result, snapshot_status
from .persist import open_saved_scene, open_session, save_session
from .scheduler import Scheduler
from .snapshot import SessionSnapshot
from .state import EditState


class Session:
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
        self.edits = EditLog(self._lock, self._history, self._scheduler, self._events.emit)
        """The edit log: atomic apply, the edit journal, refusing edits, resume and replay."""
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
        """One consistent, immutable view of edit state, results, weights and status: what
        front ends draw and session files save (any thread)."""
        with self._lock:
            return SessionSnapshot.take(self._history, self._scheduler, self.edits.mark())

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call `callback(event)` for every event from now on; returns the unsubscribe function."""
        return self._events.subscribe(callback)

    # Scene queries are the model's (`session.model.scene_hit`, `.ground_below`).
    scene_hit = Moved("model", "scene_hit")
    ground_below = Moved("model", "ground_below")

    # Status and result are the snapshot's (`snapshot().status`, `.detail`, `.result`): one
    # read model, so a reader never pairs a status with the result of another instant.
    status = Moved("snapshot", "status", read=snapshot_status, new="Session.snapshot().status")
    result = Moved("snapshot", "result", read=snapshot_result, new="Session.snapshot().result")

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
    def _edit(self, edit: Edit, make: Make, focus, preview: bool) -> None:
        """Commit the edit `make` or, `preview`, only plan the global path for it (a drag in
        progress: no new state, no history, no learning; the answer is `PreviewReady`)."""
        if preview:
            self.edits.preview(edit.text, make, focus)
        else:
            self.edits.apply(edit, make)

    def set_start(self, position, yaw: float | None = None, *, preview: bool = False) -> None:
        """Move the start pose (yaw in radians; None keeps the current one). `preview`: only
        plan the global path for it (a drag in progress)."""
        make = verbs.set_start(self.model, position, yaw)
        self._edit(Edit(EditKind.SET_START), make, position, preview)

    def set_goal(self, position, yaw: float | None = None, *, preview: bool = False) -> None:
        """Move the goal pose (yaw in radians; None keeps the current one). `preview`: only
        plan the global path for it (a drag in progress)."""
        make = verbs.set_goal(self.model, position, yaw)
        self._edit(Edit(EditKind.SET_GOAL), make, position, preview)

    def add_obstacle(self, center, size, yaw: float = 0.0) -> int:
        """Add a virtual obstacle box and return its id."""
        made: list[int] = []
        make = verbs.add_obstacle(center, size, yaw, made)
        self.edits.apply(lambda: Edit(EditKind.ADD_OBSTACLE, obstacle=made[0]), make)
        return made[0]

    def move_obstacle(
        self, obstacle_id: int, center, yaw: float | None = None, *, preview: bool = False
    ) -> None:
        """Move (and optionally turn) an obstacle box, keeping its size; `preview`: only plan
        the global path with it there (a drag in progress)."""
        self.state.obstacle(obstacle_id)  # an unknown id is an error, previewed or not
        make = verbs.move_obstacle(obstacle_id, center, yaw)
        self._edit(Edit(EditKind.MOVE_OBSTACLE, obstacle=obstacle_id), make, center, preview)

    def resize_obstacle(self, obstacle_id: int, size) -> None:
        """Give an obstacle box a new size, keeping its centre and heading."""
        make = verbs.resize_obstacle(obstacle_id, size)
        self.edits.apply(Edit(EditKind.RESIZE_OBSTACLE, obstacle=obstacle_id), make)

    def remove_obstacle(self, obstacle_id: int) -> None:
        """Delete an obstacle box (an unknown id is a SessionError)."""
        edit = Edit(EditKind.REMOVE_OBSTACLE, obstacle=obstacle_id)
        self.edits.apply(edit, lambda s: s.without_obstacle(obstacle_id))

    def clear_obstacles(self) -> None:
        """Delete every obstacle box, in one undoable edit."""
        self.edits.apply(Edit(EditKind.CLEAR_OBSTACLES), lambda s: replace(s, obstacles=()))

    def add_waypoint(self, position, index: int | None = None) -> int:
        """Add a point the global path must pass (inserted at `index`, default last); its id."""
        made: list[int] = []
        make = verbs.add_waypoint(self.model, position, index, made)
        self.edits.apply(lambda: Edit(EditKind.ADD_WAYPOINT, waypoint=made[0]), make)
        return made[0]

    def move_waypoint(self, waypoint_id: int, position, *, preview: bool = False) -> None:
        """Move a waypoint; `preview`: only plan the global path through it there."""
        self.state.waypoint(waypoint_id)
        make = verbs.move_waypoint(self.model, waypoint_id, position)
        self._edit(Edit(EditKind.MOVE_WAYPOINT, waypoint=waypoint_id), make, position, preview)

    def remove_waypoint(self, waypoint_id: int) -> None:
        """Delete a waypoint (an unknown id is a SessionError)."""
        edit = Edit(EditKind.REMOVE_WAYPOINT, waypoint=waypoint_id)
        self.edits.apply(edit, lambda s: s.without_waypoint(waypoint_id))

    def clear_waypoints(self) -> None:
        """Delete every waypoint, in one undoable edit."""
        self.edits.apply(Edit(EditKind.CLEAR_WAYPOINTS), lambda s: replace(s, waypoints=()))

    def import_waypoints(self, path: str | os.PathLike[str]) -> int:
        """Take the route from a Nav2 waypoint YAML (docs/formats.md): its last pose becomes
        the goal, the others the waypoints, in order, in one undoable edit; returns the number
        of waypoints. A bad file or a pose in geometry changes nothing."""
        from ..export.nav2 import read_nav2_waypoints

        poses = read_nav2_waypoints(path)
        self.edits.apply(Edit(EditKind.IMPORT_WAYPOINTS), verbs.route(self.model, poses, str(path)))
        return len(poses) - 1

    def undo(self) -> bool:
        """Go back one edit; False when there is nothing to undo."""
        return self.edits.step(EditKind.UNDO)

    def redo(self) -> bool:
        """Go forward one undone edit; False when there is nothing to redo."""
        return self.edits.step(EditKind.REDO)

    def restore(self, state: EditState, what: EditKind = EditKind.RESTORE) -> None:
        """Replace the whole edit state (session load); undoable."""
        if not isinstance(state, EditState):
            raise SessionError(f"restore needs an EditState, got {type(state).__name__}")
        self.edits.apply(Edit(EditKind(what)), lambda s: replace(state, version=s.version))

    def reset_weights(self) -> None:
        """Forget every learned weight (terrain priors stay) and replan."""
        self.edits.replace_weights(PositionWeights(), ActionWeights(), EditKind.RESET_WEIGHTS)

    def set_weights(self, position: PositionWeights, action: ActionWeights) -> None:
        """Replace the learned weights (session load) and replan."""
        if not isinstance(position, PositionWeights) or not isinstance(action, ActionWeights):
            raise SessionError(
                "set_weights needs PositionWeights and ActionWeights, got "
                f"{type(position).__name__} and {type(action).__name__}"
            )
        self.edits.replace_weights(position, action, EditKind.SET_WEIGHTS)

    # Moved into the `edits` group; the old names warn (DeprecationWarning) and still work.
    attach_journal = Moved("edits", "attach_journal")
    detach_journal = Moved("edits", "detach_journal")
    refuse_edits = Moved("edits", "refuse")
    resume_history = Moved("edits", "resume")
    replay = Moved("edits", "replay")

    # ================================================================== planning requests
    def plan(self) -> None:
        """Ask for one planning iteration (global + local) on the current state. It shows its
        path but commits no weights: only `learn` and `iterate` learn."""
        self._scheduler.plan()

    def plan_global(self) -> GlobalPlan:
        """The global A* path alone (paper IV.A) on the current state and learned weights,
        computed on the planner thread that owns the maps; waits for it."""
        plan = self._scheduler.plan_global().wait()
        if not isinstance(plan, GlobalPlan):
            raise SessionError("the global plan was replaced by a newer request")
        return plan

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
        result = ticket.wait() if wait else None
        return result if isinstance(result, LearningResult) else None

    def iterate(self) -> LearningResult | None:
        """Run exactly one learning iteration and wait for it (None, as from `learn`, when a
        newer request replaced it before it ran)."""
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
    """A new Session resumed from a session file (`persist.open_session`).

    The scene comes from the file's scene reference (built-in name or TOML path), the robot and
    voxel size from the file; `session_factory(file)` replaces that step (e.g. for scenes built
    in memory). Planning starts only when `autoplan` (the caller usually plans or learns next).
    """
    return open_session(path, session_factory or _session_for, autoplan=autoplan)


def _session_for(file: SessionFile) -> Session:
    """A fresh Session on a saved file's scene, robot and voxel size (no planning yet)."""
    try:
        scene = open_saved_scene(file)
        return Session(scene, file.robot, voxel_size=file.voxel_size, autoplan=False)
    except SessionError:
        raise
    except HyperGuiderError as exc:
        raise SessionError(f"{file.path}: cannot open the saved session: {exc}") from exc


__all__ = ["Session", "load_session"]
