"""Why a pose check failed, why a planning iteration stopped and why a learning run ended, as
closed sets of names instead of free text.

`str` enums, so a reason still compares equal to its text (`v.reason == "collision"`), prints
as it did in logs and serializes to the same JSON; but a typo in a comparison is a `ValueError`
at the one place strings enter (`Verdict`, a session file's reader), not a branch that silently
never runs. The human sentence (`Stop.detail`, `partial_reason`) travels beside the name, for
the operator; code branches on the name.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Reason(enum.StrEnum):
    """Why `ValidityChecker` refused a pose ('' when it did not)."""

    VALID = ""
    SUPPORT = "support"
    """No ground under the feet."""
    REACH = "reach"
    """A foot is too far from its hip."""
    KNEE = "knee"
    """A foot is too close to its hip."""
    HIP = "hip"
    """The leg's IK found no solution for another reason."""
    COLLISION = "collision"
    """The trunk or a leg touches the scene."""
    SWING = "swing"
    """A leg collides on its way between two poses."""
    CONTINUITY = "continuity"
    """A planted leg's joints jump between two checked configurations (another IK branch)."""
    BALANCE = "balance"
    """The centre of mass lies too near the edge of (or outside) the support polygon."""
    MOTION = "motion"
    """The robot collides between two states (the configurations `motion` interpolates)."""
    FOOT = "foot"
    """Only feet touch the scene, outside their foot patch (a riser, a wall, a nosing edge)."""
    SELF_COLLISION = "self_collision"
    """Two links of the robot touch (`RobotWorkspace.self_collisions`)."""


class StopReason(enum.StrEnum):
    """Why one planning iteration (global + local) ended: `LocalResult.stop_reason`,
    `IterationStats.stop_reason`, the XR status row and session files carry it."""

    REACHED = "reached"
    """The local path reached the goal."""
    MAX_STATES = "max_states"
    """`LocalPlannerParams.max_states` propagated states were used up."""
    TIME_BUDGET = "time_budget"
    """The outer wall-clock guard (`LocalPlannerParams.time_budget_s`, off by default) fired:
    unlike every other reason, a result that depends on the machine's load."""
    MAX_REQUESTS = "max_requests"
    """`LocalPlannerParams.max_requests` global plans were requested without reaching the goal."""
    SEARCH_BUDGET = "search_budget"
    """The global search's budget ran out before the goal: the path followed was partial."""
    GOAL_BLOCKED = "goal_blocked"
    """The robot cannot stand at the goal (it failed there again and again)."""
    NO_GLOBAL_PATH = "no_global_path"
    """No global path is left after learning around a failure."""
    IMPASSABLE = "impassable"
    """Learning escalated at one passage until it declared it impassable for this robot
    (`LocalResult.impassable` holds the verdict: where, why, what was measured)."""
    STUCK = "stuck"
    """The local planner stopped for another reason (its last validity `Reason` in the text)."""
    UNKNOWN = "unknown"
    """A session file from before stop reasons were named, whose text names none we know."""

    @classmethod
    def from_legacy(cls, text: str, reached_goal: bool) -> StopReason:
        """The reason an old session file's iteration stopped, from its `partial_reason`
        sentence (files written before the field existed; new ones store the name)."""
        if reached_goal:
            return cls.REACHED
        for start, reason in _LEGACY_TEXTS:
            if str(text).startswith(start):
                return reason
        return cls.UNKNOWN


_LEGACY_TEXTS: tuple[tuple[str, StopReason], ...] = (
    ("stopped after the iteration's", StopReason.TIME_BUDGET),
    ("stopped after", StopReason.MAX_STATES),
    ("gave up after", StopReason.MAX_REQUESTS),
    ("the global search budget ran out", StopReason.SEARCH_BUDGET),
    ("the robot cannot stand at the goal", StopReason.GOAL_BLOCKED),
    ("no global path after learning", StopReason.NO_GLOBAL_PATH),
    ("stopped (", StopReason.STUCK),
)
"""The sentences the planner wrote before `StopReason` existed (first match wins)."""


@dataclass(frozen=True)
class Stop:
    """Why an iteration stops short of the goal: the name code branches on and the sentence
    the operator reads (`TerminationCondition.check` returns one, or None to go on)."""

    reason: StopReason
    detail: str = ""
    """The operator's sentence (what `partial_reason` shows), e.g. with the budget's size."""

    def __str__(self) -> str:
        return self.detail


class LearningStop(enum.StrEnum):
    """Why a learning run ended (`LearningResult.stop`, `LearningFinished.stop`)."""

    CONVERGED = "converged"
    """The last iteration reached the goal and learned nothing: the path stopped changing."""
    ITERATIONS = "iterations"
    """`max_iterations` iterations ran without converging."""
    CANCELLED = "cancelled"
    """The run was cancelled between iterations (an edit, a close)."""


__all__ = ["LearningStop", "Reason", "Stop", "StopReason"]
