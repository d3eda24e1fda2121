"""Previews of drags in progress, as the scheduler queues them: at most one pending (the
newest wins), ahead of other work, pre-empting (and queueing again) a committed plan or
learning run under way; a preview never touches results, history, weights or status.

`Previews` is a component of the `Scheduler`: it is given the scheduler's condition (whose
lock guards everything here), the event hub's `emit`, and three small callables (the current
edit-state version, the job now running, and the scheduler's own way to pre-empt it), never
the scheduler itself.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from .events import Event, PreviewReady
from .jobs import Job, JobKind, PreviewRequest
from .state import EditState


class Previews:
    """The preview slot of the planner's queue and the previews' sequence numbers."""

    def __init__(
        self,
        wake: threading.Condition,
        emit: Callable[[Event], None],
        version: Callable[[], int],
        running: Callable[[], Job | None],
        preempt: Callable[[Job], None],
    ) -> None:
        self._wake = wake
        self._emit = emit
        self._version = version
        self._running = running
        self._preempt = preempt
        self.pending: Job | None = None
        """The preview the planner thread runs next (before any other job), if any."""
        self.seq = 0
        """Counts previews (`PreviewReady.seq`)."""

    def request(self, state: EditState, what: str, focus) -> int:
        """Under the lock: plan the global path for `state` (an edit being dragged, not in the
        history) ahead of other work; returns its sequence number.

        A committed plan or learning run that is under way is pre-empted (`preempt`: queued
        again, its edit state has not changed, so nothing it would compute is stale): the
        hand leads."""
        self.seq += 1
        request = PreviewRequest(state, self.seq, what, _point(focus))
        running = self._running()
        if running is not None and running.kind is JobKind.PREVIEW:
            running.cancel[0] = 1
        elif running is not None and running.kind in (JobKind.PLAN, JobKind.LEARN):
            self._preempt(running)
        old = self.pending
        if old is not None:
            old.ticket.done.set()
        self.pending = Job(JobKind.PREVIEW, preview=request)
        self._wake.notify_all()
        return request.seq

    def failed(self, what: str, message: str, focus) -> int:
        """A preview refused before planning (the pose is in a box, outside the map): said
        quietly, as a failed `PreviewReady`; returns its sequence number."""
        with self._wake:
            self.drop()
            self.seq += 1
            event = PreviewReady(
                self._version(), self.seq, what, np.zeros((0, 3)), False, message, _point(focus)
            )
        self._emit(event)
        return event.seq

    def take(self) -> Job | None:
        """Under the lock (planner thread): the pending preview, now no longer pending."""
        job, self.pending = self.pending, None
        return job

    def drop(self) -> None:
        """Under the lock: previews of an older drag are of no use any more."""
        if self.pending is not None:
            self.pending.ticket.done.set()
            self.pending = None
        running = self._running()
        if running is not None and running.kind is JobKind.PREVIEW:
            running.cancel[0] = 1


def _point(value) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in np.asarray(value, dtype=float).reshape(3))
    return (x, y, z)


__all__ = ["Previews"]
