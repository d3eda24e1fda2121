"""Previews of drags in progress, as the scheduler queues them: at most one pending (the
newest wins), ahead of other work, pre-empting (and queueing again) a committed plan or
learning run under way; a preview never touches results, history, weights or status."""

from __future__ import annotations

import threading

import numpy as np

from .events import EventHub, PreviewReady
from .jobs import Job, JobKind, PreviewRequest
from .state import EditState


class PreviewQueue:
    """The preview half of `Scheduler` (mixed into it, which provides these attributes)."""

    _lock: threading.RLock
    _wake: threading.Condition
    _hub: EventHub
    _pending: Job | None
    _pending_preview: Job | None
    _running: Job | None
    preview_seq: int

    def _state(self) -> EditState:  # provided by Scheduler
        raise NotImplementedError

    def ensure_open(self) -> None:  # provided by Scheduler
        raise NotImplementedError

    def preview(self, state: EditState, what: str, focus) -> int:
        """Under the lock: plan the global path for `state` (an edit being dragged, not in the
        history) ahead of other work; returns its sequence number.

        A committed plan or learning run that is under way is pre-empted and queued again (its
        edit state has not changed, so nothing it would compute is stale): the hand leads."""
        self.ensure_open()
        self.preview_seq += 1
        request = PreviewRequest(state, self.preview_seq, what, _point(focus))
        running = self._running
        if running is not None and running.kind is JobKind.PREVIEW:
            running.cancel[0] = 1
        elif running is not None and running.kind in (JobKind.PLAN, JobKind.LEARN):
            if not running.cancel[0] and self._pending is None:
                left = max(1, running.max_iterations - running.completed)
                again = running.kind is JobKind.LEARN and (running.continues or running.completed)
                self._pending = Job(running.kind, left, running.ticket, bool(again))
            running.cancel[0] = 1
        old = self._pending_preview
        if old is not None:
            old.ticket.done.set()
        self._pending_preview = Job(JobKind.PREVIEW, preview=request)
        self._wake.notify_all()
        return request.seq

    def preview_failed(self, what: str, message: str, focus) -> int:
        """A preview refused before planning (the pose is in a box, outside the map): said
        quietly, as a failed `PreviewReady`; returns its sequence number."""
        with self._lock:
            self.ensure_open()
            self._drop_preview()
            self.preview_seq += 1
            event = PreviewReady(
                self._state().version,
                self.preview_seq,
                what,
                np.zeros((0, 3)),
                False,
                message,
                _point(focus),
            )
        self._hub.emit(event)
        return event.seq

    def _drop_preview(self) -> None:
        """Under the lock: previews of an older drag are of no use any more."""
        if self._pending_preview is not None:
            self._pending_preview.ticket.done.set()
            self._pending_preview = None
        running = self._running
        if running is not None and running.kind is JobKind.PREVIEW:
            running.cancel[0] = 1


def _point(value) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in np.asarray(value, dtype=float).reshape(3))
    return (x, y, z)


__all__ = ["PreviewQueue"]
