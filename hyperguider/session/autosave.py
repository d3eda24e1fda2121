"""Autosave: keep a session file up to date while the operator works, without ever slowing
the session down.

The Autosaver listens to a session's events. An edit (`EditApplied`) or a finished planning
iteration (`IterationFinished`) only marks the session dirty and wakes the autosaver's own
thread; that thread waits a short moment so a burst of edits (a gizmo drag sends dozens a
second) coalesces into one write, keeps at least `min_interval` between writes, then saves the
session's *latest* snapshot atomically (`save_session`). The event callback never does I/O, so
the planner thread and the UI's callbacks are never blocked by the disk. A write that fails
(disk full, folder gone, permissions) is logged and handed to `on_error`, then retried with a
growing back-off; it is never raised into the session.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

from ..errors import SessionError
from .events import EditApplied, Event, IterationFinished, LearningFinished, Subscriber
from .journal import Journal, journal_path
from .persist import EditsLike, SessionLike, save_session


class JournalingEdits(EditsLike, Protocol):
    """What the autosaver needs of a session's edit log: the journal switched on and off."""

    def attach_journal(self, journal: Journal, before: Callable[[], None] | None = None): ...

    def detach_journal(self) -> Journal | None: ...


class SavableSession(SessionLike, Protocol):
    """What the autosaver needs of a session: save it, and hear about its changes."""

    def subscribe(self, callback: Subscriber) -> Callable[[], None]: ...

    @property
    def edits(self) -> JournalingEdits: ...


log = logging.getLogger(__name__)

_SAVE_ON = (EditApplied, IterationFinished, LearningFinished)
"""Events that change what a session file holds (state, weights, result, history)."""


class Autosaver:
    """Saves `session` to `path` after changes, debounced, on a background thread.

    `delay`: seconds to wait after the first unsaved change before writing (edits arriving
    meanwhile join the same write). `min_interval`: least seconds between two writes (0.5 gives
    at most 2 writes a second). `on_error(exc)` is called (on the autosave thread) for each
    failed write; `on_saved(path)` after each successful one. `meta` is stored in the file.

    `journal`: also keep the edit journal beside the file (journal.py): every edit is on disk
    before it is shown, the file is written once at once (naming the journal), each later
    write clears the journal, and `close` removes it once the last write succeeded. Without a
    journal the edits of the last `delay` .. `min_interval` seconds are lost in a crash.
    """

    def __init__(
        self,
        session: SavableSession,
        path: str | os.PathLike[str],
        *,
        delay: float = 0.1,
        min_interval: float = 0.5,
        retry_interval: float = 2.0,
        on_error: Callable[[Exception], None] | None = None,
        on_saved: Callable[[Path], None] | None = None,
        meta: dict[str, Any] | None = None,
        journal: bool = False,
    ) -> None:
        for name, value in (
            ("delay", delay),
            ("min_interval", min_interval),
            ("retry_interval", retry_interval),
        ):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise SessionError(
                    f"autosave {name} must be a number of seconds >= 0, got {value!r}"
                )
        self.session = session
        self.path = Path(path)
        self.delay = float(delay)
        self.min_interval = float(min_interval)
        self.retry_interval = float(retry_interval)
        self.on_error = on_error
        self.on_saved = on_saved
        self.meta = meta
        self.writes = 0
        """Successful writes so far."""
        self.failures = 0
        """Failed writes so far."""
        self.last_error: Exception | None = None
        """The last write failure, None once a write succeeds again."""

        self._cond = threading.Condition()
        self._write_lock = threading.Lock()
        self._changes = 0  # bumped by every relevant event
        self._saved_changes = 0  # value of _changes covered by the last successful write
        self._dirty_since: float | None = None
        self._last_write = -math.inf
        self._retry_at = -math.inf
        self._backoff = self.retry_interval
        self._closed = False
        self._journal: Journal | None = None
        if journal:
            self._journal = Journal(journal_path(self.path))
            # The first snapshot names the journal; edits wait until it is on disk.
            session.edits.attach_journal(self._journal, before=self._first_write)
        self._thread = threading.Thread(target=self._run, name="hyperguider-autosave", daemon=True)
        self._thread.start()
        self._unsubscribe = session.subscribe(self._on_event)

    # ------------------------------------------------------------------ public
    @property
    def dirty(self) -> bool:
        """Whether changes happened since the last successful write."""
        with self._cond:
            return self._changes != self._saved_changes

    def flush(self) -> bool:
        """Write the latest state now (in the calling thread) and wait for it; True on success.

        A failure is reported like any autosave failure (log, `on_error`), not raised.
        """
        with self._cond:
            changes = self._changes
        return self._write(changes)

    def close(self) -> bool:
        """Stop listening, stop the thread and write what is unsaved (idempotent); True when the
        file holds the latest state."""
        with self._cond:
            if self._closed:
                return self.last_error is None
            self._closed = True
            self._cond.notify_all()
        self._unsubscribe()
        self._thread.join(timeout=30)
        journal = self.session.edits.detach_journal() if self._journal is not None else None
        if journal is None and not (self.dirty or self.writes == 0):
            return True
        ok = self.flush()  # without the journal's mark: this file holds every edit
        if journal is not None:
            journal.close()
            if ok:
                try:
                    journal.path.unlink()
                except OSError:
                    pass  # an empty or covered journal is ignored on resume anyway
        return ok

    def __enter__(self) -> Autosaver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _on_event(self, event: Event) -> None:
        """Session callback: mark dirty and wake the thread; no I/O, no waiting."""
        if not isinstance(event, _SAVE_ON):
            return
        with self._cond:
            self._changes += 1
            if self._dirty_since is None:
                self._dirty_since = time.monotonic()
            self._cond.notify_all()

    def _due(self) -> float | None:
        """Under the lock: when the next write should start (None when clean)."""
        if self._changes == self._saved_changes or self._dirty_since is None:
            return None
        return max(
            self._dirty_since + self.delay, self._last_write + self.min_interval, self._retry_at
        )

    def _run(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._closed:
                        return
                    due = self._due()
                    now = time.monotonic()
                    if due is not None and due <= now:
                        break
                    self._cond.wait(None if due is None else due - now)
                changes = self._changes
            self._write(changes)

    def _first_write(self) -> None:
        """Under the session's lock: the snapshot that names the new journal."""
        save_session(self.session, self.path, meta=self.meta)
        self.writes += 1
        self._last_write = time.monotonic()

    def _write(self, changes: int) -> bool:
        with self._write_lock:
            started = time.monotonic()
            try:
                snap = save_session(self.session, self.path, meta=self.meta)
                mark = getattr(snap, "journal", None)
                if self._journal is not None and mark is not None and mark.id == self._journal.id:
                    self._journal.compact(mark.seq)
            except Exception as exc:  # disk full, permissions, a bug: never into the session
                with self._cond:
                    self.failures += 1
                    first = self.last_error is None
                    self.last_error = exc
                    self._last_write = started
                    self._retry_at = time.monotonic() + self._backoff
                    self._backoff = min(self._backoff * 2, 60.0)
                if first:
                    log.warning("autosave to %s failed: %s", self.path, exc)
                else:
                    log.debug("autosave to %s failed again: %s", self.path, exc)
                self._call(self.on_error, exc)
                return False
            with self._cond:
                self.writes += 1
                self.last_error = None
                self._backoff = self.retry_interval
                self._retry_at = -math.inf
                self._last_write = started
                self._saved_changes = max(self._saved_changes, changes)
                # Changes that arrived during the write start a new debounce window.
                self._dirty_since = None if self._changes == self._saved_changes else started
            self._call(self.on_saved, self.path)
            return True

    @staticmethod
    def _call(callback: Callable | None, arg: Any) -> None:
        if callback is None:
            return
        try:
            callback(arg)
        except Exception:
            log.exception("autosave callback %r failed", callback)


__all__ = ["Autosaver"]
