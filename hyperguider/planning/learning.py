"""The learning loop of the paper (V.A): plan again and again with the accumulated weights until
the path length stops changing, recording the metrics of Table I for every iteration."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from .local_planner import LocalResult, path_length
from .reasons import LearningStop, StopReason


@dataclass(frozen=True)
class IterationStats:
    """One row of the paper's Table I, plus what the paper leaves implicit."""

    index: int
    """1-based iteration number."""
    time_s: float
    """Computation time of the iteration (global and local planning)."""
    path_states: int
    """Path length as the paper counts it: the number of local states."""
    requests: int
    """Global plans requested by the local planner, the first one included."""
    position_weights: int
    """Number of learned positional weights after the iteration."""
    action_weights: int
    """Number of learned action weights after the iteration."""
    reached_goal: bool
    path_length_m: float = 0.0
    """Trunk path length in metres."""
    partial_reason: str = ""
    """Why the iteration stopped short of the goal, for the operator ('' when it reached it)."""
    stop_reason: StopReason = StopReason.REACHED
    """Why the iteration ended, as a name (a session file's text becomes the enum here)."""

    escalations: int = 0
    """Failures that repeated at one passage and taught nothing (the learning rule
    escalated)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "stop_reason", StopReason(self.stop_reason))

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class LearningResult:
    """All iterations of one learning run and the last local plan."""

    iterations: list[IterationStats] = field(default_factory=list)
    converged: bool = False
    """True when the path length stopped changing with the goal reached."""
    stop: LearningStop = LearningStop.ITERATIONS
    """Why the run ended (converged, out of iterations, cancelled)."""
    total_time_s: float = 0.0
    final: LocalResult | None = None
    """The last iteration's local result (its states are the path to show)."""

    @property
    def impassable(self):
        """The `learning_rule.Impassable` verdict that ended the run, or None."""
        return None if self.final is None else self.final.impassable

    def to_dict(self) -> dict:
        """The run as plain data (what `hyperguider plan --json` writes, less the header)."""
        keys = (
            "index",
            "time_s",
            "path_states",
            "requests",
            "position_weights",
            "action_weights",
            "reached_goal",
            "stop_reason",
        )
        return {
            "converged": self.converged,
            "stop": self.stop.value,
            "total_time_s": self.total_time_s,
            "iterations": [{k: getattr(it, k) for k in keys} for it in self.iterations],
        }

    def table(self) -> str:
        """The per-iteration table in the shape of the paper's Table I."""
        head = (
            f"{'iter':>4} {'time s':>8} {'states':>7} {'requests':>8} "
            f"{'pos w':>6} {'act w':>6}  goal"
        )
        rows = [head]
        for it in self.iterations:
            rows.append(
                f"{it.index:>4} {it.time_s:>8.3f} {it.path_states:>7} {it.requests:>8} "
                f"{it.position_weights:>6} {it.action_weights:>6}  "
                f"{'yes' if it.reached_goal else 'no'}"
            )
        return "\n".join(rows)


def is_converged(iterations: list[IterationStats]) -> bool:
    """The paper's stopping rule, made exact: the last iteration reached the goal and learned
    nothing (one request: its first plan). An iteration is a pure function of the edit state
    and the weights, so every further iteration would repeat it exactly: the path length has
    stopped changing without running one more to see it."""
    if not iterations:
        return False
    b = iterations[-1]
    return b.reached_goal and b.requests == 1


def learn(
    run_iteration: Callable[[], LocalResult],
    position_weights,
    action_weights,
    *,
    max_iterations: int = 10,
    on_iteration: Callable[[IterationStats, LocalResult], None] | None = None,
    cancel: np.ndarray | None = None,
    first_index: int = 1,
) -> LearningResult:
    """Run `run_iteration` (one global + local planning pass that learns into the given weight
    maps) until convergence, an impassable verdict or `max_iterations`; the weight maps keep
    what was learned."""
    if max_iterations < 1:
        raise ValueError(f"max_iterations must be at least 1, got {max_iterations}")
    result = LearningResult()
    t_start = time.perf_counter()
    for k in range(first_index, first_index + max_iterations):
        t0 = time.perf_counter()
        local = run_iteration()
        stats = IterationStats(
            index=k,
            time_s=time.perf_counter() - t0,
            path_states=len(local.states),
            requests=local.requests,
            position_weights=len(position_weights),
            action_weights=len(action_weights),
            reached_goal=local.reached_goal,
            path_length_m=path_length(local.states),
            partial_reason=local.partial_reason,
            stop_reason=local.stop_reason,
            escalations=local.escalations,
        )
        result.iterations.append(stats)
        result.final = local
        if on_iteration is not None:
            on_iteration(stats, local)
        if is_converged(result.iterations):
            result.converged, result.stop = True, LearningStop.CONVERGED
            break
        if local.impassable is not None:
            break  # a verdict: it stands until an operator edits the scene or the poses
        if cancel is not None and cancel[0]:
            result.stop = LearningStop.CANCELLED
            break
    result.total_time_s = time.perf_counter() - t_start
    return result
