"""What `Session.snapshot()` returns: one consistent, immutable view of the session."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..planning.learning import IterationStats
from .fileformat import JournalMark
from .jobs import Progress, Status
from .results import PlanResult, StandableMap
from .state import EditState

if TYPE_CHECKING:
    from .history import EditHistory
    from .scheduler import Scheduler


@dataclass(frozen=True)
class SessionSnapshot:
    """A consistent, immutable view of the session for rendering or saving."""

    state: EditState
    status: Status
    """A `Status` ('idle', 'planning', 'learning' or 'error')."""
    detail: str
    result: PlanResult | None
    """Latest completed result for `state` (None while none is ready or after an error)."""
    history: tuple[IterationStats, ...]
    """Iterations of the current learning run (and single iterations since the last reset)."""
    position_weights: tuple[np.ndarray, np.ndarray] = field(repr=False)
    """Learned positional weights as (keys (N, 3), values (N,))."""
    action_weights: tuple[np.ndarray, np.ndarray] = field(repr=False)
    """Learned action weights as (keys (N, 4), values (N,))."""
    standable: StandableMap | None = field(default=None, repr=False)
    """The standable cells with the boxes, as last published by the planner thread: an
    immutable copy (its `version` is the edit state whose boxes it holds, which `state` may
    have passed while a job syncs). Front ends draw this, never the planner's live maps."""
    progress: Progress | None = None
    """How far the running job is (None when idle)."""
    undo: tuple[EditState, ...] = field(default=(), repr=False)
    """The states undo leads back to, oldest first."""
    redo: tuple[EditState, ...] = field(default=(), repr=False)
    """The states redo leads forward to, oldest first."""
    journal: JournalMark | None = None
    """The edit journal this snapshot is consistent with (its id and last record), if any."""

    @classmethod
    def take(
        cls, history: EditHistory, scheduler: Scheduler, journal: JournalMark | None
    ) -> SessionSnapshot:
        """Under the session's lock: the snapshot of these components at this instant."""
        undo, redo = history.stacks()
        return cls(
            state=history.state,
            status=scheduler.status[0],
            detail=scheduler.status[1],
            result=scheduler.result,
            history=tuple(scheduler.history),
            position_weights=scheduler.learned_pos.to_arrays(),
            action_weights=scheduler.learned_act.to_arrays(),
            standable=scheduler.standable,
            progress=scheduler.progress,
            undo=undo,
            redo=redo,
            journal=journal,
        )


__all__ = ["SessionSnapshot"]
