"""The planning pipeline of one job, run on the planner thread: bring the world up to date
with the edit state, snap start, waypoints and goal to standable cells, and run the learning
loop (paper V.A) with the local planner (IV.B) requesting global plans (IV.A).

It holds no session state: the weights it learns into are copies handed in by the scheduler,
which decides after each iteration whether they are committed."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ..errors import HyperGuiderError, InvalidPoseError, PlanningCancelled
from ..mapping import ActionWeights, PositionWeights
from ..planning.global_planner import GlobalPlan, snap_notice
from ..planning.learning import IterationStats, LearningResult, learn
from ..planning.local_planner import LocalPlanner, LocalPlannerParams, LocalResult
from ..planning.problem import PlanningProblem, TerminationCondition
from ..planning.world import PlanningWorld
from .events import Event, GlobalPathReady, LocalProgress, OperatorNotice, PreviewReady
from .jobs import Job, JobKind, Progress
from .state import EditState


@dataclass(frozen=True)
class Speculation:
    """A completed PLAN job's iteration, kept aside with the weights it would have learned.

    Planning is a function of (edit state, weights), so a learning run asked for on the same
    state and committed weights takes it as its first iteration instead of computing it again:
    the outcome is the same whether the plan finished before `learn()` or not."""

    version: int
    """Edit-state version it was planned on."""
    generation: int
    """Generation of the committed weights it started from."""
    position: PositionWeights
    """Positional weights after the iteration."""
    action: ActionWeights
    """Action weights after the iteration."""
    stats: IterationStats
    local: LocalResult


log = logging.getLogger(__name__)

IterationHook = Callable[[IterationStats, LocalResult, PositionWeights, ActionWeights], None]
"""Called after each completed iteration with the weights as learned so far; it may raise
PlanningCancelled to stop the run (the scheduler does when the job became stale)."""


def _overwrite(target: PositionWeights | ActionWeights, source) -> None:
    """Make `target` hold exactly `source`'s weights (in place: the loop holds `target`)."""
    target.reset()
    keys, values = source.to_arrays()
    if len(keys):
        target.add_many(keys, values)


class Pipeline:
    """Runs jobs on one PlanningWorld; owned by the planner thread, like the world itself."""

    def __init__(
        self,
        world: PlanningWorld,
        params: LocalPlannerParams,
        emit: Callable[[Event], None],
        progress: Callable[[Progress], None],
    ) -> None:
        self.world = world
        self.params = params
        self._emit = emit
        self._progress = progress
        self._local: LocalPlanner | None = None
        self._noticed: tuple[int, tuple[str, ...]] | None = None

    def snap_all(
        self, state: EditState, *, notify: bool = True
    ) -> tuple[tuple[int, int, int], list]:
        """Start cell and target cells (waypoints, then the goal); a pose moved to a nearby
        standable cell is said once per edit state as an OperatorNotice, with the distance
        (not for a drag's preview, `notify` False: only a committed pose is worth a notice)."""
        world = self.world
        named = [("start", state.start)]
        named += [(f"waypoint {wid}", p) for wid, p in state.waypoints]
        named.append(("goal", state.goal))
        cells = [world.snap(pose, what) for what, pose in named]
        if not notify:
            return cells[0], cells[1:]
        notes = [
            snap_notice(world.spec, pose.xyz, c, w)
            for (w, pose), c in zip(named, cells, strict=True)
        ]
        said = (state.version, tuple(n for n in notes if n))
        if said[1] and said != self._noticed:
            for note in said[1]:
                self._emit(OperatorNotice(state.version, note))
        self._noticed = said
        return cells[0], cells[1:]

    def sync(self, state: EditState) -> None:
        """Make the world's maps hold the state's obstacles; refuse poses inside a box."""
        world = self.world
        world.sync_obstacles(state.obstacle_map)
        for what, pose in (("start", state.start), ("goal", state.goal)):
            oid = world.obstacle_containing(pose.xyz)
            if oid is not None:
                raise InvalidPoseError(
                    f"{what} {tuple(np.round(pose.xyz, 3).tolist())} is inside obstacle {oid}"
                )

    def plan_global(
        self,
        state: EditState,
        pos: PositionWeights,
        act: ActionWeights,
        job: Job,
        *,
        notify: bool = True,
    ) -> GlobalPlan:
        """The global path alone, through every waypoint, with the terrain prior and weights."""
        world = self.world
        start_cell, targets = self.snap_all(state, notify=notify)
        return world.global_planner().plan(
            start_cell,
            targets,
            position_weights=world.weights_for_search(pos),
            action_weights=act,
            cancel=job.cancel,
        )

    def preview(
        self, job: Job, version: int, pos: PositionWeights, act: ActionWeights
    ) -> PreviewReady:
        """A PREVIEW job's answer: the global path for its edit state (not the session's).
        Every failure is quiet, a PreviewReady with `ok` False; only cancelling raises."""
        request = job.preview
        assert request is not None
        points = np.zeros((0, 3))
        ok, message = True, ""
        try:
            self.sync(request.state)
            plan = self.plan_global(request.state, pos, act, job, notify=False)
            points = self.world.spec.index_to_world(np.asarray(plan.cells).reshape(-1, 3))
            if plan.partial:
                ok, message = False, "no path found within the search budget"
        except PlanningCancelled:
            raise
        except HyperGuiderError as exc:
            ok, message = False, str(exc)
        except Exception as exc:  # a bug: log it, but a preview never alarms the operator
            log.exception("preview crashed")
            ok, message = False, f"internal error {type(exc).__name__}"
        return PreviewReady(version, request.seq, request.what, points, ok, message, request.focus)

    def termination(self, job: Job) -> TerminationCondition:
        """When one of `job`'s iterations stops: cancelled, or out of work (states, requests),
        or past the wall-clock guard where the params set one."""
        prm = self.params
        return TerminationCondition(job.cancel, prm.time_budget_s, prm.max_states, prm.max_requests)

    def run(
        self,
        job: Job,
        state: EditState,
        pos: PositionWeights,
        act: ActionWeights,
        *,
        first_index: int,
        adopt: Speculation | None,
        on_iteration: IterationHook,
    ) -> LearningResult:
        """Run `job`'s iterations on `state`, learning into `pos` and `act` (copies)."""
        world = self.world
        if self._local is None:
            self._local = world.local_planner(self.params)
        local = self._local
        version = state.version
        start_cell, targets = self.snap_all(state)
        planner = world.global_planner()
        request_no = [0]
        plan_cells = [0]
        iteration = [first_index]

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
            self._progress(
                Progress(
                    version,
                    job.kind,
                    iteration[0] - first_index + 1,
                    job.max_iterations,
                    states,
                    requests,
                    target,
                    plan_cells[0],
                )
            )

        sx, sy, sz = (int(v) for v in start_cell)
        problem = PlanningProblem(
            state.start, state.goal, (sx, sy, sz), tuple(targets), planner,
            world.weights_for_search(pos), act,
        )  # fmt: skip
        adopted = [adopt]
        previous: list[LocalResult | None] = [None]  # the run's last iteration

        def run_iteration() -> LocalResult:
            request_no[0] = 0
            if adopted[0] is not None:
                _overwrite(pos, adopted[0].position)
                _overwrite(act, adopted[0].action)
                return adopted[0].local
            return local.solve(
                problem, self.termination(job), progress=on_progress, on_global_plan=on_plan,
                memory=previous[0].memory if previous[0] is not None else None,
            )  # fmt: skip

        def each(stats: IterationStats, res: LocalResult) -> None:
            if adopted[0] is not None:
                # The adopted iteration's time is the time it took when it was computed.
                stats = replace(stats, time_s=adopted[0].stats.time_s)
                adopted[0] = None
            on_iteration(stats, res, pos, act)
            previous[0] = res
            iteration[0] = stats.index + 1

        result = learn(
            run_iteration,
            pos,
            act,
            max_iterations=job.max_iterations if job.kind is JobKind.LEARN else 1,
            on_iteration=each,
            cancel=job.cancel,
            first_index=first_index,
        )
        if adopt is not None and result.iterations:
            first = result.iterations[0]
            result.iterations[0] = replace(first, time_s=adopt.stats.time_s)
            result.total_time_s += adopt.stats.time_s - first.time_s
        return result


__all__ = ["IterationHook", "Pipeline", "Speculation"]
