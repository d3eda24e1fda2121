"""Edits as typed records: what an `EditApplied` event says was done, and to which object.

Front ends used to read the edit's kind and ids back out of a text like 'move_obstacle 3'.
Now the session sends an `Edit`: its `kind` (a str enum, so it logs and journals as the old
text) and the session's own id of the obstacle or waypoint it touched. `Edit.text` is that
human text, exactly as the journal has always written it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class EditKind(enum.StrEnum):
    """Every way the session's edit state or weights change."""

    SET_START = "set_start"
    SET_GOAL = "set_goal"
    ADD_OBSTACLE = "add_obstacle"
    MOVE_OBSTACLE = "move_obstacle"
    RESIZE_OBSTACLE = "resize_obstacle"
    REMOVE_OBSTACLE = "remove_obstacle"
    CLEAR_OBSTACLES = "clear_obstacles"
    ADD_WAYPOINT = "add_waypoint"
    MOVE_WAYPOINT = "move_waypoint"
    REMOVE_WAYPOINT = "remove_waypoint"
    CLEAR_WAYPOINTS = "clear_waypoints"
    IMPORT_WAYPOINTS = "import_waypoints"
    UNDO = "undo"
    REDO = "redo"
    RESTORE = "restore"
    """The whole edit state replaced (a session loaded)."""
    RESUME = "resume"
    """A session resumed from its journal."""
    SET_WEIGHTS = "set_weights"
    RESET_WEIGHTS = "reset_weights"


WEIGHT_EDITS = frozenset({EditKind.SET_WEIGHTS, EditKind.RESET_WEIGHTS})
"""The kinds that replace the learned weights rather than the edit state."""

_NAMES_AN_ID = frozenset(
    {
        EditKind.MOVE_OBSTACLE,
        EditKind.RESIZE_OBSTACLE,
        EditKind.REMOVE_OBSTACLE,
        EditKind.MOVE_WAYPOINT,
        EditKind.REMOVE_WAYPOINT,
    }
)
"""Kinds whose text has named the id since the first journal (add_* have not: the id is made
by the edit); kept so journals and logs read as before."""


@dataclass(frozen=True)
class Edit:
    """One edit: its kind and the session id of the obstacle or waypoint it touched."""

    kind: EditKind
    obstacle: int | None = None
    """`EditState.obstacles` id for the obstacle kinds (add_obstacle included), else None."""
    waypoint: int | None = None
    """`EditState.waypoints` id for the waypoint kinds (add_waypoint included), else None."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", EditKind(self.kind))  # an unknown text raises here

    @property
    def text(self) -> str:
        """The human text: 'set_goal', 'add_obstacle', 'move_obstacle 3', ..."""
        ident = self.obstacle if self.obstacle is not None else self.waypoint
        if self.kind in _NAMES_AN_ID and ident is not None:
            return f"{self.kind.value} {ident}"
        return self.kind.value

    @classmethod
    def from_text(cls, text: str) -> Edit:
        """The record `text` names (a journal's 'what': 'set_goal', 'move_obstacle 3', ...);
        ValueError for a text no edit writes."""
        kind, _, ident = str(text).partition(" ")
        k = EditKind(kind)
        if not ident:
            return cls(k)
        if k not in _NAMES_AN_ID:
            raise ValueError(f"{text!r}: {kind} names no id")
        n = int(ident)
        return cls(k, obstacle=n) if "obstacle" in k.value else cls(k, waypoint=n)

    @property
    def changes_weights(self) -> bool:
        """Whether the learned weights (not the edit state) were replaced."""
        return self.kind in WEIGHT_EDITS


__all__ = ["WEIGHT_EDITS", "Edit", "EditKind"]
