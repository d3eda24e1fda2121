"""Which edit handle a desktop gizmo moves, as a typed key instead of an 'obstacle:<id>' text.

The key carries the session's own obstacle or waypoint id (the one `EditApplied.edit`, the XR
protocol and `Session.move_obstacle` use), so nothing parses an id back out of a string.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Handle(enum.StrEnum):
    """The kinds of thing a gizmo moves."""

    START = "start"
    GOAL = "goal"
    OBSTACLE = "obstacle"
    WAYPOINT = "waypoint"


@dataclass(frozen=True)
class GizmoKey:
    """One gizmo: its handle kind and, for obstacles and waypoints, the session's id."""

    handle: Handle
    id: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "handle", Handle(self.handle))
        if (self.id is None) != (self.handle in (Handle.START, Handle.GOAL)):  # one per pose
            raise ValueError(f"a {self.handle.value} gizmo has an id only for obstacles/waypoints")

    @classmethod
    def obstacle(cls, oid: int) -> GizmoKey:
        return cls(Handle.OBSTACLE, int(oid))

    @classmethod
    def waypoint(cls, wid: int) -> GizmoKey:
        return cls(Handle.WAYPOINT, int(wid))

    def __str__(self) -> str:
        """For messages and logs: 'goal', 'obstacle:3' (the text the operator always saw)."""
        return self.handle.value if self.id is None else f"{self.handle.value}:{self.id}"


START = GizmoKey(Handle.START)
GOAL = GizmoKey(Handle.GOAL)

__all__ = ["GOAL", "START", "GizmoKey", "Handle"]
