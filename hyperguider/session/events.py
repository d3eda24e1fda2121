"""What a Session tells its subscribers. Small frozen dataclasses, one per kind of news.

Subscribers (the viser app, the XR bridge, tests, batch runners) are called on the session's
planner thread, or on the editing thread for `EditApplied`; they must return quickly and must
not call blocking Session methods such as `wait()` or `learn()` from inside the callback.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..planning.learning import IterationStats
from ..planning.reasons import LearningStop, StopReason
from .edits import Edit
from .jobs import Status


@dataclass(frozen=True)
class EditApplied:
    """The edit state changed (an edit, undo, redo or load); `version` counts edits.

    Read `edit` (its kind and the session's obstacle or waypoint id), never parse `what`."""

    version: int
    """Edit-state version the session now holds."""
    edit: Edit
    """What was done, typed."""

    @property
    def what(self) -> str:
        """The edit's human text, e.g. 'set_goal' or 'move_obstacle 3' (for logs and people)."""
        return self.edit.text


@dataclass(frozen=True)
class StatusChanged:
    """The planner's status line."""

    version: int
    """Edit-state version the status refers to."""
    status: Status
    """The planner's status (a str enum: it still equals 'idle', 'planning', ...)."""
    detail: str = ""
    """Human-readable detail: 'iteration 2', an error message, ..."""


@dataclass(frozen=True)
class GlobalPathReady:
    """A global plan was computed (the first of a run, or a replan request of the local planner)."""

    version: int
    """Edit-state version it was planned for."""
    cells: np.ndarray
    """(N, 3) int voxel cells, start to goal."""
    points: np.ndarray
    """(N, 3) float world positions of the cells' centres."""
    cost: float
    """A* cost in voxel units."""
    expansions: int
    """A* expansions it took."""
    request: int
    """1 for the first plan of an iteration, then 2, 3, ... for the local planner's requests."""
    partial: bool = False
    """True when the search budget ran out before the goal."""


@dataclass(frozen=True)
class LocalProgress:
    """The local planner is walking the global path."""

    version: int
    """Edit-state version."""
    states: int
    """Local states so far."""
    requests: int
    """Global plan requests so far."""
    target: int = 0
    """Index of the global-path cell the local planner is heading for."""
    cells: int = 0
    """Number of cells in the global path it follows."""


@dataclass(frozen=True)
class IterationFinished:
    """One planning iteration (global + local) finished; its result is now the session's."""

    version: int
    """Edit-state version."""
    stats: IterationStats
    """The iteration's row of the paper's Table I."""
    trunk_path: np.ndarray = field(repr=False)
    """(N, 3) trunk positions of the local path."""


@dataclass(frozen=True)
class LearningFinished:
    """A learning run (several iterations) ended."""

    version: int
    """Edit-state version."""
    converged: bool
    """Whether the path length stopped changing with the goal reached."""
    iterations: tuple[IterationStats, ...]
    """All iterations of the run."""
    stop: LearningStop = LearningStop.ITERATIONS
    """Why the run ended (`converged` is `stop is LearningStop.CONVERGED`)."""


@dataclass(frozen=True)
class PlanningFailed:
    """Planning for this edit state failed; the previous completed result stays on show."""

    version: int
    """Edit-state version."""
    message: str
    """What went wrong, for the operator."""
    kind: str
    """The error's class name (NoPathError, InvalidPoseError, ...; PartialPath for a path
    that stops short of the goal)."""
    stop: StopReason | None = None
    """For a PartialPath: why the iteration stopped short, by name (None otherwise)."""


@dataclass(frozen=True)
class PassageImpassable:
    """Learning declared a passage impassable for this robot (`learning_rule.Impassable`):
    the verdict of the edit state `version`, which the next edit clears (front ends drop it
    once their state's version is past it; learning resumes on the new state)."""

    version: int
    """Edit-state version the verdict belongs to."""
    position: np.ndarray
    """(3,) world position of the place (m), for a marker."""
    cause: str
    """'width', 'turn', 'headroom' or the failed rule."""
    measured: float
    """The measured free width there (m)."""
    needed: float
    """What the robot needs for `cause` (m; nan for a rule)."""
    text: str
    """One line: 'no way through at (x, y) m: free width ... where go1 needs ... to turn'."""


@dataclass(frozen=True)
class OperatorNotice:
    """Something the operator should know that is not an error, e.g. a pose that was moved to
    the nearest standable cell (sent once per edit state, when it first applies)."""

    version: int
    """Edit-state version."""
    message: str
    """One line, in metres."""


@dataclass(frozen=True)
class PreviewReady:
    """A preview of a gizmo drag was planned: the global path alone (paper IV.A) for an edit
    not yet committed. It learns nothing, changes neither the edit state nor the history, and
    a failure here is quiet (`ok` False) rather than a `PlanningFailed`."""

    version: int
    """Committed edit-state version the preview was made from (it is still on show)."""
    seq: int
    """Counts previews within the session; a larger one is newer."""
    what: str
    """The edit previewed, e.g. 'set_goal' or 'move_obstacle 3'."""
    points: np.ndarray = field(repr=False)
    """(N, 3) world positions of the global path's cells (what was found, may be empty)."""
    ok: bool = True
    """False when no global path reaches the target from here (the preview shows why)."""
    message: str = ""
    """Why the preview failed, for a quiet label; empty when ok."""
    focus: tuple[float, float, float] | None = None
    """Where the dragged thing is in this preview (for the label)."""


@dataclass(frozen=True)
class StandableChanged:
    """The planner thread synced new obstacles into its maps and published the standable cells
    that hold them (`SessionSnapshot.standable`, an immutable copy): redraw that layer."""

    version: int
    """Edit-state version whose obstacles the published cells hold."""
    world_version: int
    """The maps' own version (`WorldData.version`) the copy was taken at."""


Event = (
    EditApplied
    | StatusChanged
    | GlobalPathReady
    | LocalProgress
    | IterationFinished
    | LearningFinished
    | PlanningFailed
    | PassageImpassable
    | OperatorNotice
    | PreviewReady
    | StandableChanged
)


Subscriber = Callable[[Event], None]
"""What `Session.subscribe` takes."""

log = logging.getLogger(__name__)


class EventHub:
    """The session's subscribers, and the one way events reach them."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: list[Subscriber] = []

    def subscribe(self, callback: Subscriber) -> Callable[[], None]:
        """Call `callback(event)` for every event from now on; returns the unsubscribe function."""
        with self._lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subscribers:
                    self._subscribers.remove(callback)

        return unsubscribe

    def emit(self, event: Event) -> None:
        """Call every subscriber, outside any lock; one that raises is logged and skipped."""
        with self._lock:
            subs = list(self._subscribers)
        for cb in subs:
            try:
                cb(event)
            except Exception:  # a broken subscriber must not stop planning
                log.exception("session subscriber %r failed on %s", cb, type(event).__name__)
