"""Why a pose check failed, as a closed set of names instead of free text.

A `str` enum, so a reason still compares equal to its old text (`v.reason == "collision"`),
prints as it did in logs, and serializes to the same JSON; but a typo in a comparison is now a
`ValueError` at the one place strings enter (`Verdict`), not a branch that silently never runs.
"""

from __future__ import annotations

import enum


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


__all__ = ["Reason"]
