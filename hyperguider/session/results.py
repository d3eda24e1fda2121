"""What the planner thread publishes: the latest iteration's result (`PlanResult`), the
impassable verdict in force, and the standable cells (`StandableMap`). Immutable values that
the scheduler writes and the snapshot, the session file and the front ends read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planning.global_planner import GlobalPlan
from ..planning.learning import IterationStats
from ..planning.learning_rule import Impassable
from ..planning.local_planner import FollowedPath, RobotState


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
    followed: FollowedPath | None = None
    """The whole global path the local path followed, with its replanned pieces."""
    impassable: Impassable | None = None
    """The verdict when learning declared a passage impassable in this iteration: it holds
    for `version` only (an edit makes the result stale, and the verdict with it)."""

    def global_cells(self) -> np.ndarray | None:
        """(M, 3) int cells of the whole global path the local path followed, start to goal
        (the last plan alone starts where the robot backed up to before the last replan);
        None when there is no global plan."""
        if self.followed is not None and self.followed.pieces:
            return self.followed.cells
        if self.global_plan is None:
            return None
        return np.asarray(self.global_plan.cells, dtype=np.int64).reshape(-1, 3)


def verdict_in_force(result: PlanResult | None, version: int) -> Impassable | None:
    """The impassable verdict that holds for edit-state `version`: the result's, while no edit
    came after it (an operator's edit clears the verdict, and learning resumes)."""
    if result is None or result.version != version:
        return None
    return result.impassable


@dataclass(frozen=True)
class StandableMap:
    """The standable cells as published by the planner thread: an immutable copy, made when
    the world's maps changed, so the draw thread never reads the array the planner updates."""

    world_version: int
    """`WorldData.version` the copy was taken at."""
    cells: np.ndarray
    """(nx, ny, nz) bool, read-only."""
    version: int = 0
    """Edit-state version whose obstacles the cells hold (the latest state the planner thread
    synced; a snapshot's `state` may be newer while its job is still syncing)."""


__all__ = ["PlanResult", "StandableMap", "verdict_in_force"]
