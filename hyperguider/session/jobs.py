"""What the planner thread is asked to do: typed jobs, the tickets callers wait on, and the
typed progress of the job that runs."""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass, field

import numpy as np

from ..planning.global_planner import GlobalPlan
from ..planning.learning import LearningResult
from .state import EditState


class Status(enum.StrEnum):
    """The planner's status line (a str, so `snapshot().status == "idle"` keeps working)."""

    IDLE = "idle"
    PLANNING = "planning"
    LEARNING = "learning"
    ERROR = "error"


class JobKind(enum.Enum):
    """The two kinds of planning work, which differ in what they may change."""

    PLAN = "plan"
    """One iteration on the current state and weights; shows its path, never commits weights
    (so whether an edit's background plan finished before the next command never matters)."""
    LEARN = "learn"
    """Up to `max_iterations` iterations; each one commits its weights when it completes, and
    one that is cancelled leaves none behind."""
    GLOBAL = "global"
    """Only the global A* path (paper IV.A) on the current state and weights; learns nothing
    and publishes no result (`hyperguider plan --global-only`)."""
    PREVIEW = "preview"
    """The global path for an edit not yet committed (a gizmo being dragged), published as
    `PreviewReady`: learns nothing, keeps the result, history and status as they are."""


@dataclass
class Ticket:
    """What a caller waits on; shared by a job and the job that continues it after an edit."""

    done: threading.Event = field(default_factory=threading.Event)
    result: LearningResult | GlobalPlan | None = None
    error: BaseException | None = None

    def wait(self) -> LearningResult | GlobalPlan | None:
        """Block until the job is done; its result (None when a newer request replaced it),
        or raise the error it failed with."""
        self.done.wait()
        if self.error is not None:
            raise self.error
        return self.result


@dataclass
class Job:
    """One request to the planner thread."""

    kind: JobKind
    max_iterations: int = 1
    ticket: Ticket = field(default_factory=Ticket)
    continues: bool = False
    """A learning run restarted on a new edit state: it keeps the run's history."""
    cancel: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.uint8))
    """Set to 1 to stop the job at the next check (shared with the planners' inner loops)."""
    inputs: tuple[int, int] | None = None
    """(edit-state version, weight generation) the job started from; None until it starts."""
    preview: PreviewRequest | None = None
    """What a PREVIEW job plans (its own edit state, never the session's)."""
    completed: int = 0
    """Iterations of this job that completed (a pre-empted learning run resumes the rest)."""


@dataclass(frozen=True)
class PreviewRequest:
    """An edit to preview: the edit state it would make, and what to label it."""

    state: EditState
    """The edit state as it would be after the edit (not in the history)."""
    seq: int
    """Counts previews within the session."""
    what: str
    """The edit, e.g. 'set_goal'."""
    focus: tuple[float, float, float]
    """Where the dragged thing is."""


@dataclass(frozen=True)
class Progress:
    """How far the running job is, for progress bars (no string parsing needed)."""

    version: int
    """Edit-state version the job plans for."""
    kind: JobKind
    """Planning one iteration or learning."""
    iteration: int
    """1-based iteration within the job."""
    iterations: int
    """Iterations the job may run (1 for a plan)."""
    states: int = 0
    """Local states of the running iteration so far."""
    requests: int = 0
    """Global plan requests of the running iteration so far."""
    target: int = 0
    """Index of the global-path cell the local planner is heading for."""
    cells: int = 0
    """Cells of the global path it follows."""

    @property
    def fraction(self) -> float:
        """Rough share of the job done, in [0, 1): iterations done plus the share of the
        running one's global path walked."""
        walked = min(1.0, self.target / self.cells) if self.cells else 0.0
        return min(0.99, (self.iteration - 1 + walked) / max(1, self.iterations))


__all__ = ["Job", "JobKind", "PreviewRequest", "Progress", "Status", "Ticket"]
