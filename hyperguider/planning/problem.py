"""What one planning iteration is asked to solve, and when it must stop (OMPL's split of a
problem definition from the planner and its termination condition).

An iteration is bounded by work (states and global plan requests), so that the same inputs
give the same result at any load; the wall-clock budget is only an outer safety net (off by
default), and when it fires the result says so (`StopReason.TIME_BUDGET`)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import PlanningCancelled
from ..pose import Pose
from .global_planner import GlobalPlanner
from .reasons import Stop, StopReason


@dataclass(frozen=True)
class PlanningProblem:
    """Start, goal, the waypoint cells between them and the world's global planner, plus the
    weight maps the iteration reads and learns into."""

    start: Pose
    goal: Pose
    start_cell: tuple[int, int, int]
    targets: Sequence[tuple[int, int, int]]
    """Waypoint cells in order, the goal cell last."""
    planner: GlobalPlanner
    position_weights: object
    """Positional weights ĥ (an object with `add(cell, w)`, `__len__` and `to_arrays()`)."""
    action_weights: object
    """Action weights f̂ (same interface, keyed by (cell, action index))."""


@dataclass
class TerminationCondition:
    """One place that says when an iteration must stop: cancelled (raises), out of time, too
    many states or too many global plan requests (the iteration ends as partial)."""

    cancel: np.ndarray | None = None
    """1-element flag array; non-zero cancels (PlanningCancelled)."""
    time_budget_s: float | None = None
    max_states: int | None = None
    max_requests: int | None = None
    started: float = field(default_factory=time.perf_counter)

    def scale_budget(self, path_length_m: float, reference_m: float | None) -> None:
        """Scale the time budget by how much longer than `reference_m` the path is."""
        if self.time_budget_s is not None and reference_m:
            self.time_budget_s *= max(1.0, float(path_length_m) / float(reference_m))

    def cancelled(self) -> bool:
        return self.cancel is not None and bool(self.cancel[0])

    def check(self, attempts: int, states: int, requests: int) -> Stop | None:
        """None while the iteration may go on, else why it stops. Raises PlanningCancelled."""
        if self.cancelled():
            raise PlanningCancelled("cancelled")
        if self.max_states is not None and max(attempts, states) >= self.max_states:
            return Stop(
                StopReason.MAX_STATES, f"stopped after {attempts} propagated states (max_states)"
            )
        if self.time_budget_s is not None:
            if time.perf_counter() - self.started > self.time_budget_s:
                return Stop(
                    StopReason.TIME_BUDGET,
                    f"stopped by the wall-clock guard after the iteration's "
                    f"{self.time_budget_s:g} s time budget (a load-dependent result)",
                )
        return None

    def may_request(self, requests: int) -> Stop | None:
        """None when another global plan may be requested, else why not."""
        if self.max_requests is not None and requests >= self.max_requests:
            return Stop(
                StopReason.MAX_REQUESTS,
                f"gave up after {requests} global plan requests (max_requests)",
            )
        return None


__all__ = ["PlanningProblem", "TerminationCondition"]
