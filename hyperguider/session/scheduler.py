"""The job scheduler and the planner thread: which planning work runs next, what a finished
iteration publishes, and which learned weights are committed.

Reproducible learning: planning is a function of (edit state, committed weights), and only
LEARN jobs commit weights, one complete iteration at a time, under the lock, and only while
the job is still current. A PLAN job (the one every edit starts in the background, or
`plan()`) never commits weights; a learning run asked for on the same state and weights takes
its finished iteration as its first one (or lets it finish first) instead of computing it
again. So a script of edits and commands ends with the same weights and path however late the
planner thread runs; docs/architecture.md has the rules.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from ..errors import HyperGuiderError, PlanningCancelled, SessionError
from ..mapping import ActionWeights, PositionWeights
from ..planning.learning import IterationStats, LearningResult
from ..planning.local_planner import LocalPlannerParams, LocalResult
from ..planning.world import PlanningWorld
from .events import (
    EventHub,
    IterationFinished,
    LearningFinished,
    PassageImpassable,
    PlanningFailed,
    StandableChanged,
    StatusChanged,
)
from .jobs import Job, JobKind, Progress, Status, Ticket
from .pipeline import Pipeline, Speculation
from .previews import Previews
from .results import PlanResult, StandableMap
from .state import EditState

log = logging.getLogger(__name__)


class Scheduler:
    """Owns the planner thread, the queue of (at most one pending) job, and what planning
    publishes: committed weights, the latest result, the run's history, status and progress.

    Every field is guarded by `lock`, which the Session shares so that a snapshot of edit
    state and published results is taken at one instant."""

    def __init__(
        self,
        world: PlanningWorld,
        params: LocalPlannerParams,
        hub: EventHub,
        lock: threading.RLock,
        current_state: Callable[[], EditState],
        *,
        autoplan: bool,
    ) -> None:
        self.world = world
        self.autoplan = autoplan
        self._hub = hub
        self._lock = lock
        self._wake = threading.Condition(lock)
        self._state = current_state
        self._pipeline = Pipeline(world, params, hub.emit, self._record_progress)
        self.learned_pos = PositionWeights()
        self.learned_act = ActionWeights()
        self.generation = 0
        """Bumped whenever the committed weights change."""
        self.result: PlanResult | None = None
        self.history: list[IterationStats] = []
        self.status: tuple[Status, str] = (Status.IDLE, "")
        self.progress: Progress | None = None
        self.standable = self._publish_standable(current_state().version)
        self._speculation: Speculation | None = None
        self._pending: Job | None = None
        self._running: Job | None = None
        version, running = (lambda: self._state().version), (lambda: self._running)
        self.previews = Previews(self._wake, hub.emit, version, running, self._preempt)
        """Previews of drags in progress (previews.py), queued ahead of other work."""
        self.learn_on_edit = 0
        """Iterations of learning a committed edit starts (0: a single plan that learns
        nothing, the default for scripted sessions; the operator app learns on every commit)."""
        self._closed = False
        self._thread = threading.Thread(
            target=self._worker, name="hyperguider-planner", daemon=True
        )
        self._thread.start()

    # ================================================================== requests (any thread)
    def state_changed(self, *, edit: bool = True) -> None:
        """Under the lock: drop results of the old state, cancel stale work, ask for a replan
        (a learning run of `learn_on_edit` iterations when `edit` is an operator's commit)."""
        self.result = None
        self.previews.drop()
        running = self._running
        if running is not None:
            running.cancel[0] = 1
        if running is not None and running.kind is JobKind.LEARN:
            # An edit during learning continues the learning on the new state.
            self._submit(Job(JobKind.LEARN, running.max_iterations, running.ticket, True))
        elif self.autoplan:
            pending = self._pending
            ticket = pending.ticket if pending else Ticket()
            if pending is not None and pending.kind is JobKind.LEARN:
                pass  # a pending learning run already learns on the new state
            elif edit and self.learn_on_edit > 0:
                self._submit(Job(JobKind.LEARN, self.learn_on_edit, ticket))
            else:
                self._submit(Job(JobKind.PLAN, 1, ticket))

    def plan(self) -> None:
        """Ask for one planning iteration on the current state (replaces running work)."""
        with self._lock:
            self.ensure_open()
            if self._running is not None:
                self._running.cancel[0] = 1
            self._submit(Job(JobKind.PLAN, 1))

    def plan_global(self) -> Ticket:
        """Queue a global-only plan on the current state; the ticket's result is the plan."""
        with self._lock:
            self.ensure_open()
            if self._running is not None:
                self._running.cancel[0] = 1
            job = Job(JobKind.GLOBAL)
            self._submit(job)
            return job.ticket

    def learn(self, n: int) -> Ticket:
        """Queue a learning run of up to `n` iterations; the ticket tells when it is done."""
        with self._lock:
            self.ensure_open()
            running = self._running
            if running is not None and not self._same_inputs(running):
                running.cancel[0] = 1
            job = Job(JobKind.LEARN, n)
            self._submit(job)
            return job.ticket

    def _same_inputs(self, job: Job) -> bool:
        """Under the lock: whether `job` is a PLAN on the current state and weights, whose
        iteration a learning run may take over (so it is not cancelled)."""
        return (
            job.kind is JobKind.PLAN
            and not job.cancel[0]
            and job.inputs == (self._state().version, self.generation)
        )

    def replace_weights(self, position: PositionWeights, action: ActionWeights) -> None:
        """Under the lock: new committed weights (reset or load); replans."""
        self.learned_pos = position.copy()
        self.learned_act = action.copy()
        self.generation += 1
        self._speculation = None
        self.state_changed(edit=False)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the planner is idle; False on timeout."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while (
                self._pending is not None
                or self.previews.pending is not None
                or self._running is not None
            ):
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
            self.previews.drop()
            self._wake.notify_all()
        self._thread.join(timeout=10)

    def ensure_open(self) -> None:
        if self._closed:
            raise SessionError("the session is closed")

    def _preempt(self, running: Job) -> None:
        """Under the lock: stop a committed plan or learning run for a preview, and queue what
        it had left again (its edit state is unchanged, so nothing it computed is stale)."""
        if not running.cancel[0] and self._pending is None:
            left = max(1, running.max_iterations - running.completed)
            again = running.kind is JobKind.LEARN and (running.continues or running.completed)
            self._pending = Job(running.kind, left, running.ticket, bool(again))
        running.cancel[0] = 1

    def _submit(self, job: Job) -> None:
        """Under the lock: make `job` the next one (it replaces any pending job)."""
        old = self._pending
        if old is not None and old.ticket is not job.ticket:
            if old.kind is JobKind.LEARN and job.kind is JobKind.PLAN:
                return  # a pending learning run already replans the new state
            old.ticket.done.set()
        self._pending = job
        self._wake.notify_all()

    # ================================================================== planner thread
    def set_status(self, status: Status, detail: str = "", version: int | None = None) -> None:
        with self._lock:
            self.status = (status, detail)
            v = self._state().version if version is None else version
        self._hub.emit(StatusChanged(v, status, detail))

    def _record_progress(self, progress: Progress) -> None:
        with self._lock:
            self.progress = progress

    def _publish_standable(self, version: int) -> StandableMap:
        """Planner thread (or the constructor, before it starts): copy the changed map."""
        cells = np.array(self.world.standable, copy=True)
        cells.setflags(write=False)
        return StandableMap(self.world.version, cells, version)

    def _worker(self) -> None:
        while True:
            with self._lock:
                while self._pending is None and self.previews.pending is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    self._running = None
                    self._wake.notify_all()
                    return
                preview = self.previews.take()  # the hand leads
                if preview is not None:
                    job = preview
                else:
                    job, self._pending = self._pending, None
                self._running = job
                state = self._state()
                job.inputs = (state.version, self.generation)
            try:
                if job.kind is JobKind.PREVIEW:
                    self._run_preview(job, state.version)
                else:
                    self._run_job(job, state)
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
                self._finish(job, state.version)

    def _finish(self, job: Job, version: int) -> None:
        with self._lock:
            self._running = None
            self.progress = None
            pending = self._pending
            superseded = pending is not None and pending.ticket is job.ticket
            if superseded:
                job.ticket.error = None
            else:
                job.ticket.done.set()
            busy = (Status.PLANNING, Status.LEARNING)
            idle = self._pending is None and self.status[0] in busy
            if idle:
                self.status = (Status.IDLE, "")
            self._wake.notify_all()
        if idle:
            self._hub.emit(StatusChanged(version, Status.IDLE, ""))

    def _fail(self, version: int, exc: BaseException) -> None:
        with self._lock:
            stale = version != self._state().version
        if stale:
            return
        self._hub.emit(PlanningFailed(version, str(exc), type(exc).__name__))
        self.set_status(Status.ERROR, str(exc), version)

    def _run_preview(self, job: Job, version: int) -> None:
        """A PREVIEW job: the global path alone for the previewed state, published unless a
        newer edit or preview made it stale; it touches no result, history or status."""
        with self._lock:
            pos, act = self.learned_pos.copy(), self.learned_act.copy()
        event = self._pipeline.preview(job, version, pos, act)
        with self._lock:
            if job.cancel[0]:
                return
        self._hub.emit(event)

    def _run_job(self, job: Job, state: EditState) -> None:
        version = state.version
        learning = job.kind is JobKind.LEARN
        busy = Status.LEARNING if learning else Status.PLANNING
        self.set_status(busy, "syncing map", version)
        try:
            self._pipeline.sync(state)
        finally:  # the maps hold the boxes even when a pose inside one is refused
            if self.world.version != self.standable.world_version:
                standable = self._publish_standable(version)
                with self._lock:
                    self.standable = standable
                self._hub.emit(StandableChanged(version, standable.world_version))
        if job.kind is JobKind.GLOBAL:
            with self._lock:
                pos, act = self.learned_pos.copy(), self.learned_act.copy()
            job.ticket.result = self._pipeline.plan_global(state, pos, act, job)
            return
        with self._lock:
            if learning and not job.continues:
                self.history.clear()
            first_index = len(self.history) + 1
            pos, act = self.learned_pos.copy(), self.learned_act.copy()
            generation = self.generation
            spec = self._speculation
            adopt = (
                spec
                if learning
                and spec
                and (spec.version, spec.generation)
                == (
                    version,
                    generation,
                )
                else None
            )
            self.progress = Progress(version, job.kind, 1, job.max_iterations)
        if learning:
            self.set_status(busy, f"iteration {first_index}", version)

        def on_iteration(
            stats: IterationStats, res: LocalResult, p: PositionWeights, a: ActionWeights
        ) -> None:
            with self._lock:
                if job.cancel[0]:
                    raise PlanningCancelled("stale")
                job.completed += 1
                if learning:
                    self.learned_pos, self.learned_act = p.copy(), a.copy()
                    self.generation += 1
                    self._speculation = None
                else:
                    self._speculation = Speculation(
                        version, generation, p.copy(), a.copy(), stats, res
                    )
                self.history.append(stats)
                self.result = PlanResult(
                    version, res.global_plan, tuple(res.states), stats, res.followed,
                    res.impassable,
                )  # fmt: skip
            trunk = np.array([s.position for s in res.states])
            self._hub.emit(IterationFinished(version, stats, trunk))
            verdict = res.impassable
            if verdict is not None:
                self._hub.emit(
                    PassageImpassable(
                        version,
                        verdict.position,
                        verdict.cause,
                        verdict.measured,
                        verdict.needed,
                        verdict.text,
                    )  # fmt: skip
                )
            if learning and stats.index < first_index + job.max_iterations - 1:
                self.set_status(busy, f"iteration {stats.index + 1}", version)

        result: LearningResult = self._pipeline.run(
            job,
            state,
            pos,
            act,
            first_index=first_index,
            adopt=adopt,
            on_iteration=on_iteration,
        )
        job.ticket.result = result
        if learning:
            its = tuple(result.iterations)
            self._hub.emit(LearningFinished(version, result.converged, its, result.stop))
        final = result.iterations[-1]
        if not final.reached_goal:
            message = f"goal not reached: {final.partial_reason}"
            self._hub.emit(PlanningFailed(version, message, "PartialPath", final.stop_reason))
            self.set_status(Status.ERROR, message, version)


__all__ = ["Scheduler"]
