"""The Session: the one owner of an operator's mutable state and of the planner thread.

Front ends (the viser app, the XR bridge), scripted tests and batch runners all drive a
Session the same way: call edit methods from any thread, subscribe to events, read
`snapshot()`. Every edit makes a new immutable `EditState`, cancels planning work that became
stale, and asks the planner thread for a new plan; a result is only ever published for the edit
state it was computed for, so a view never shows a mix of two.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..errors import (
    HyperGuiderError,
    InvalidPoseError,
    PlanningCancelled,
    SessionError,
)
from ..mapping import ActionWeights, PositionWeights
from ..planning.global_planner import GlobalPlan
from ..planning.learning import IterationStats, LearningResult, learn
from ..planning.local_planner import LocalPlannerParams, LocalResult, RobotState
from ..planning.world import PlanningWorld, box_contains
from ..pose import Pose
from .events import (
    EditApplied,
    Event,
    GlobalPathReady,
    IterationFinished,
    LearningFinished,
    LocalProgress,
    PlanningFailed,
    StatusChanged,
)
from .state import EditState, make_box, make_pose

log = logging.getLogger(__name__)

Subscriber = Callable[[Event], None]


@dataclass(frozen=True)
class PlanResult:
    """The latest completed planning iteration, for the edit state it was computed for."""

    version: int
    """Edit-state version it belongs to."""
    global_plan: GlobalPlan | None
    """The global plan the local path follows."""
    states: tuple[RobotState, ...]
    """The local path."""
    stats: IterationStats
    """Its row of the paper's Table I."""


@dataclass(frozen=True)
class SessionSnapshot:
    """A consistent, immutable view of the session for rendering or saving."""

    state: EditState
    status: str
    detail: str
    result: PlanResult | None
    """Latest completed result for `state` (None while none is ready or after an error)."""
    history: tuple[IterationStats, ...]
    """Iterations of the current learning run (and single iterations since the last reset)."""
    position_weights: tuple[np.ndarray, np.ndarray] = field(repr=False)
    """Learned positional weights as (keys (N, 3), values (N,))."""
    action_weights: tuple[np.ndarray, np.ndarray] = field(repr=False)
    """Learned action weights as (keys (N, 4), values (N,))."""


@dataclass
class _Ticket:
    """What a caller waits on; shared by a job and the job that continues it after an edit."""

    done: threading.Event = field(default_factory=threading.Event)
    result: LearningResult | None = None
    error: BaseException | None = None


@dataclass
class _Job:
    kind: str  # "plan" (one iteration) or "learn"
    max_iterations: int = 1
    ticket: _Ticket = field(default_factory=_Ticket)
    cancel: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.uint8))


class Session:
    """A planning session on one scene and robot.

    Construction loads the scene and robot and builds the maps (seconds for a large scene);
    everything after that is incremental.
    """

    def __init__(
        self,
        scene="stairs10",
        robot: str | None = None,
        *,
        voxel_size: float | None = None,
        params: LocalPlannerParams | None = None,
        autoplan: bool = True,
        max_iterations: int = 10,
        history_limit: int = 200,
    ) -> None:
        from ..robot import load_robot
        from ..scene import Scene, load_scene

        self.scene = scene if isinstance(scene, Scene) else load_scene(scene)
        self.robot = load_robot(robot or self.scene.robot)
        if voxel_size is not None and not (np.isfinite(voxel_size) and 0.005 <= voxel_size <= 1):
            raise SessionError(f"voxel_size must be between 0.005 and 1 m, got {voxel_size}")
        self.world = PlanningWorld(self.scene, self.robot, voxel_size)
        self.params = params or LocalPlannerParams()
        self.autoplan = autoplan
        self.max_iterations = int(max_iterations)

        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self._state = EditState(
            start=self.world.seat(self.scene.start), goal=self.world.seat(self.scene.goal)
        )
        self._undo: deque[EditState] = deque(maxlen=history_limit)
        self._redo: deque[EditState] = deque(maxlen=history_limit)
        self._learned_pos = PositionWeights()
        self._learned_act = ActionWeights()
        self._result: PlanResult | None = None
        self._history: list[IterationStats] = []
        self._status = ("idle", "")
        self._subscribers: list[Subscriber] = []
        self._pending: _Job | None = None
        self._running: _Job | None = None
        self._closed = False
        self._thread = threading.Thread(
            target=self._worker, name="hyperguider-planner", daemon=True
        )
        self._thread.start()
        if autoplan:
            self.plan()

    # ================================================================== reading
    @property
    def state(self) -> EditState:
        with self._lock:
            return self._state

    @property
    def status(self) -> tuple[str, str]:
        with self._lock:
            return self._status

    @property
    def result(self) -> PlanResult | None:
        with self._lock:
            return self._result

    @property
    def position_weights(self) -> PositionWeights:
        """A copy of the learned positional weights."""
        with self._lock:
            return self._learned_pos.copy()

    @property
    def action_weights(self) -> ActionWeights:
        """A copy of the learned action weights."""
        with self._lock:
            return self._learned_act.copy()

    def snapshot(self) -> SessionSnapshot:
        with self._lock:
            return SessionSnapshot(
                state=self._state,
                status=self._status[0],
                detail=self._status[1],
                result=self._result,
                history=tuple(self._history),
                position_weights=self._learned_pos.to_arrays(),
                action_weights=self._learned_act.to_arrays(),
            )

    # ================================================================== persistence
    def save(self, path, *, meta: dict | None = None) -> None:
        """Write the session to one file, atomically (format: docs/sessions.md)."""
        from .persist import save_session

        save_session(self, path, meta=meta)

    @classmethod
    def load(cls, path, **kwargs) -> Session:
        """A new Session resumed from a session file."""
        from .persist import load_session

        return load_session(path, **kwargs)

    def autosave(self, path, **kwargs):
        """Keep `path` up to date after edits and iterations; returns the Autosaver (close it)."""
        from .autosave import Autosaver

        return Autosaver(self, path, **kwargs)

    def export(self, path, **kwargs) -> Path:
        """Write the latest completed plan: .json (hyperguider-path), .mcap (Foxglove) or a
        ROS 2 bag folder; options as `hyperguider.export.export_plan` (format, speed, storage)."""
        from ..export import export_session

        return export_session(self, path, **kwargs)

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call `callback(event)` for every event from now on; returns the unsubscribe function."""
        with self._lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subscribers:
                    self._subscribers.remove(callback)

        return unsubscribe

    # ================================================================== edits
    def _check_free(self, pose: Pose, what: str, state: EditState) -> None:
        """Refuse a start/goal/waypoint outside the map, in scene geometry or in a box."""
        spec = self.world.spec
        idx = spec.world_to_index(pose.xyz)
        if not spec.contains(idx):
            lo, hi = spec.origin_array, spec.upper
            raise InvalidPoseError(
                f"{what} {tuple(np.round(pose.xyz, 3).tolist())} is outside the map "
                f"(x {lo[0]:.2f}..{hi[0]:.2f}, y {lo[1]:.2f}..{hi[1]:.2f}, "
                f"z {lo[2]:.2f}..{hi[2]:.2f})"
            )
        if self.world.voxels.base[tuple(idx)]:
            raise InvalidPoseError(
                f"{what} {tuple(np.round(pose.xyz, 3).tolist())} is inside the scene geometry"
            )
        for oid, box in state.obstacles:
            if box_contains(box, pose.xyz):
                raise InvalidPoseError(
                    f"{what} {tuple(np.round(pose.xyz, 3).tolist())} is inside obstacle {oid}"
                )

    def _apply(self, what: str, make: Callable[[EditState], EditState]) -> EditState:
        """Build the next edit state from the current one, publish it and replan."""
        with self._lock:
            self._ensure_open()
            old = self._state
            new = make(old)
            if new == old:
                return old
            new = replace(new, version=old.version + 1)
            self._undo.append(old)
            self._redo.clear()
            self._state = new
            self._on_state_changed()
        self._emit(EditApplied(new.version, what))
        return new

    def _on_state_changed(self) -> None:
        """Under the lock: drop results of the old state, cancel stale work, ask for a replan."""
        self._result = None
        running = self._running
        if running is not None:
            running.cancel[0] = 1
        if running is not None and running.kind == "learn":
            # An edit during learning continues the learning on the new state.
            self._submit(_Job("learn", running.max_iterations, running.ticket))
        elif self.autoplan:
            pending = self._pending
            if pending is None or pending.kind != "learn":
                self._submit(_Job("plan", 1, pending.ticket if pending else _Ticket()))

    def set_start(self, position, yaw: float | None = None) -> None:
        """Move the start pose (yaw in radians; None keeps the current one)."""
        pose = make_pose(position, yaw, what="start", default_yaw=self.state.start.yaw)
        self._check_free(pose, "start", self.state)
        self._apply("set_start", lambda s: replace(s, start=pose))

    def set_goal(self, position, yaw: float | None = None) -> None:
        """Move the goal pose (yaw in radians; None keeps the current one)."""
        pose = make_pose(position, yaw, what="goal", default_yaw=self.state.goal.yaw)
        self._check_free(pose, "goal", self.state)
        self._apply("set_goal", lambda s: replace(s, goal=pose))

    def add_obstacle(self, center, size, yaw: float = 0.0) -> int:
        """Add a virtual obstacle box and return its id."""
        box = make_box(center, size, yaw)
        holder: list[int] = []

        def make(s: EditState) -> EditState:
            new, oid = s.with_obstacle(box)
            holder.append(oid)
            return new

        self._apply("add_obstacle", make)
        return holder[0]

    def move_obstacle(self, obstacle_id: int, center, yaw: float | None = None) -> None:
        """Move (and optionally turn) an obstacle box."""
        old = self.state.obstacle(obstacle_id)
        box = make_box(center, old.size, old.yaw if yaw is None else yaw)
        self._apply(
            f"move_obstacle {obstacle_id}", lambda s: s.with_obstacle_replaced(obstacle_id, box)
        )

    def resize_obstacle(self, obstacle_id: int, size) -> None:
        old = self.state.obstacle(obstacle_id)
        box = make_box(old.center, size, old.yaw)
        self._apply(
            f"resize_obstacle {obstacle_id}", lambda s: s.with_obstacle_replaced(obstacle_id, box)
        )

    def remove_obstacle(self, obstacle_id: int) -> None:
        self.state.obstacle(obstacle_id)
        self._apply(f"remove_obstacle {obstacle_id}", lambda s: s.without_obstacle(obstacle_id))

    def clear_obstacles(self) -> None:
        self._apply("clear_obstacles", lambda s: replace(s, obstacles=()))

    def add_waypoint(self, position, index: int | None = None) -> int:
        """Add a point the global path must pass (inserted at `index`, default last); its id."""
        pose = make_pose(position, 0.0, what="waypoint")
        self._check_free(pose, "waypoint", self.state)
        holder: list[int] = []

        def make(s: EditState) -> EditState:
            new, wid = s.with_waypoint(pose, index)
            holder.append(wid)
            return new

        self._apply("add_waypoint", make)
        return holder[0]

    def move_waypoint(self, waypoint_id: int, position) -> None:
        self.state.waypoint(waypoint_id)
        pose = make_pose(position, 0.0, what="waypoint")
        self._check_free(pose, "waypoint", self.state)
        self._apply(
            f"move_waypoint {waypoint_id}", lambda s: s.with_waypoint_moved(waypoint_id, pose)
        )

    def remove_waypoint(self, waypoint_id: int) -> None:
        self.state.waypoint(waypoint_id)
        self._apply(f"remove_waypoint {waypoint_id}", lambda s: s.without_waypoint(waypoint_id))

    def clear_waypoints(self) -> None:
        self._apply("clear_waypoints", lambda s: replace(s, waypoints=()))

    def undo(self) -> bool:
        """Go back one edit; False when there is nothing to undo."""
        return self._step_history(self._undo, self._redo, "undo")

    def redo(self) -> bool:
        return self._step_history(self._redo, self._undo, "redo")

    def _step_history(self, source: deque, sink: deque, what: str) -> bool:
        with self._lock:
            self._ensure_open()
            if not source:
                return False
            target = source.pop()
            sink.append(self._state)
            new = replace(target, version=self._state.version + 1)
            self._state = new
            self._on_state_changed()
        self._emit(EditApplied(new.version, what))
        return True

    def restore(self, state: EditState, what: str = "restore") -> None:
        """Replace the whole edit state (session load); undoable."""
        if not isinstance(state, EditState):
            raise SessionError(f"restore needs an EditState, got {type(state).__name__}")
        self._apply(what, lambda s: replace(state, version=s.version))

    def reset_weights(self) -> None:
        """Forget every learned weight (terrain priors stay) and replan."""
        with self._lock:
            self._ensure_open()
            self._learned_pos.reset()
            self._learned_act.reset()
            self._history.clear()
            self._on_state_changed()
            version = self._state.version
        self._emit(EditApplied(version, "reset_weights"))

    def set_weights(self, position: PositionWeights, action: ActionWeights) -> None:
        """Replace the learned weights (session load) and replan."""
        if not isinstance(position, PositionWeights) or not isinstance(action, ActionWeights):
            raise SessionError(
                "set_weights needs PositionWeights and ActionWeights, got "
                f"{type(position).__name__} and {type(action).__name__}"
            )
        with self._lock:
            self._ensure_open()
            self._learned_pos = position.copy()
            self._learned_act = action.copy()
            self._on_state_changed()
            version = self._state.version
        self._emit(EditApplied(version, "set_weights"))

    # ================================================================== planning requests
    def plan(self) -> None:
        """Ask for one planning iteration (global + local) on the current state."""
        with self._lock:
            self._ensure_open()
            if self._running is not None:
                self._running.cancel[0] = 1
            self._submit(_Job("plan", 1))

    def learn(
        self, max_iterations: int | None = None, *, wait: bool = True
    ) -> LearningResult | None:
        """Iterate planning with the accumulated weights until the path length stops changing.

        Blocks until done when `wait` (edits from other threads during the run restart the
        remaining iterations on the new state); raises the planning error if it failed.
        """
        if max_iterations is None:
            n = self.max_iterations
        elif isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer):
            raise SessionError(f"max_iterations must be an integer, got {max_iterations!r}")
        else:
            n = int(max_iterations)
        if n < 1:
            raise SessionError(f"max_iterations must be at least 1, got {max_iterations}")
        with self._lock:
            self._ensure_open()
            if self._running is not None:
                self._running.cancel[0] = 1
            self._history.clear()
            job = _Job("learn", n)
            self._submit(job)
        if not wait:
            return None
        job.ticket.done.wait()
        if job.ticket.error is not None:
            raise job.ticket.error
        return job.ticket.result

    def iterate(self) -> LearningResult:
        """Run exactly one learning iteration and wait for it."""
        return self.learn(1)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the planner is idle; False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while self._pending is not None or self._running is not None:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._wake.wait(left)
            return True

    def close(self) -> None:
        """Stop the planner thread (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._running is not None:
                self._running.cancel[0] = 1
            if self._pending is not None:
                self._pending.ticket.done.set()
                self._pending = None
            self._wake.notify_all()
        self._thread.join(timeout=10)

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _ensure_open(self) -> None:
        if self._closed:
            raise SessionError("the session is closed")

    def _submit(self, job: _Job) -> None:
        """Under the lock: make `job` the next one (it replaces any pending job)."""
        old = self._pending
        if old is not None and old.ticket is not job.ticket:
            if old.kind == "learn" and job.kind == "plan":
                return  # a pending learning run already replans the new state
            old.ticket.done.set()
        self._pending = job
        self._wake.notify_all()

    # ================================================================== planner thread
    def _emit(self, event: Event) -> None:
        with self._lock:
            subs = list(self._subscribers)
        for cb in subs:
            try:
                cb(event)
            except Exception:  # a broken subscriber must not stop planning
                log.exception("session subscriber %r failed on %s", cb, type(event).__name__)

    def _set_status(self, status: str, detail: str = "", version: int | None = None) -> None:
        with self._lock:
            self._status = (status, detail)
            v = self._state.version if version is None else version
        self._emit(StatusChanged(v, status, detail))

    def _worker(self) -> None:
        local = None
        while True:
            with self._lock:
                while self._pending is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    self._running = None
                    self._wake.notify_all()
                    return
                job, self._pending = self._pending, None
                self._running = job
                state = self._state
                pos = self._learned_pos.copy()
                act = self._learned_act.copy()
            try:
                if local is None:
                    local = self.world.local_planner(self.params)
                self._run_job(job, state, pos, act, local)
            except PlanningCancelled:
                pass
            except HyperGuiderError as exc:
                job.ticket.error = exc
                self._fail(state.version, exc)
            except Exception as exc:  # a bug: report it, keep the thread alive
                log.exception("planner crashed")
                job.ticket.error = exc
                self._fail(state.version, exc)
            finally:
                with self._lock:
                    self._running = None
                    pending = self._pending
                    superseded = pending is not None and pending.ticket is job.ticket
                    if superseded:
                        job.ticket.error = None
                    else:
                        job.ticket.done.set()
                    if self._pending is None and self._status[0] in ("planning", "learning"):
                        self._status = ("idle", "")
                        idle = True
                    else:
                        idle = False
                    self._wake.notify_all()
                if idle:
                    self._emit(StatusChanged(state.version, "idle", ""))

    def _fail(self, version: int, exc: BaseException) -> None:
        with self._lock:
            stale = version != self._state.version
        if stale:
            return
        self._emit(PlanningFailed(version, str(exc), type(exc).__name__))
        self._set_status("error", str(exc), version)

    def _run_job(self, job: _Job, state: EditState, pos, act, local) -> None:
        world = self.world
        version = state.version
        learning = job.kind == "learn"
        self._set_status("learning" if learning else "planning", "syncing map", version)
        world.sync_obstacles(state.obstacle_map)
        for what, pose in (("start", state.start), ("goal", state.goal)):
            oid = world.obstacle_containing(pose.xyz)
            if oid is not None:
                raise InvalidPoseError(
                    f"{what} {tuple(np.round(pose.xyz, 3).tolist())} is inside obstacle {oid}"
                )
        start_cell = world.snap(state.start, "start")
        targets = [world.snap(p, f"waypoint {wid}") for wid, p in state.waypoints]
        targets.append(world.snap(state.goal, "goal"))
        planner = world.global_planner()
        request_no = [0]
        plan_cells = [0]

        def on_plan(plan: GlobalPlan) -> None:
            request_no[0] += 1
            plan_cells[0] = len(plan.cells)
            self._emit(
                GlobalPathReady(
                    version,
                    plan.cells,
                    world.spec.index_to_world(plan.cells),
                    float(plan.cost),
                    int(plan.expansions),
                    request_no[0],
                    bool(plan.partial),
                )
            )

        def on_progress(states: int, requests: int, target: int) -> None:
            self._emit(LocalProgress(version, states, requests, target, plan_cells[0]))

        search_pos = world.weights_for_search(pos)

        def run_iteration() -> LocalResult:
            request_no[0] = 0
            return local.run(
                state.start,
                state.goal,
                planner,
                targets,
                start_cell,
                search_pos,
                act,
                cancel=job.cancel,
                progress=on_progress,
                on_global_plan=on_plan,
            )

        def on_iteration(stats: IterationStats, res: LocalResult) -> None:
            with self._lock:
                if job.cancel[0]:
                    raise PlanningCancelled("stale")
                self._learned_pos = pos.copy()
                self._learned_act = act.copy()
                self._history.append(stats)
                self._result = PlanResult(version, res.global_plan, tuple(res.states), stats)
            trunk = np.array([s.position for s in res.states])
            self._emit(IterationFinished(version, stats, trunk))
            if learning and stats.index < first_index + job.max_iterations - 1:
                self._set_status("learning", f"iteration {stats.index + 1}", version)

        with self._lock:
            first_index = len(self._history) + 1
        if learning:
            self._set_status("learning", f"iteration {first_index}", version)
        result = learn(
            run_iteration,
            pos,
            act,
            max_iterations=job.max_iterations,
            on_iteration=on_iteration,
            cancel=job.cancel,
            first_index=first_index,
        )
        job.ticket.result = result
        if learning:
            self._emit(LearningFinished(version, result.converged, tuple(result.iterations)))
        final = result.iterations[-1]
        if not final.reached_goal:
            self._emit(
                PlanningFailed(version, f"goal not reached: {final.partial_reason}", "PartialPath")
            )
            self._set_status("error", f"goal not reached: {final.partial_reason}", version)


__all__ = ["PlanResult", "Session", "SessionSnapshot"]
