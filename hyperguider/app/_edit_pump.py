"""The edit pump: gizmo drags arrive on viser's event loop far faster than the session can
plan, so the edit layer queues them here and one thread of its own (`hyperguider-edits`) sends
the latest pose per gizmo at most every `PREVIEW_INTERVAL_S`, a drag's end at once, and a
rested pose once its delay passes."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from ..errors import HyperGuiderError
from ._gizmo_key import GizmoKey

log = logging.getLogger(__name__)

PREVIEW_INTERVAL_S = 0.05
"""At most this often a drag's latest pose is previewed (a global plan takes ~10 ms)."""


class EditPump:
    """Sends the latest pending edit per key at most every `interval` seconds (drag end: now),
    and a key's deferred edit once nothing new came for it in its delay (the hand rested).

    Edits run on the pump's own thread, so a gizmo callback never waits for the session."""

    def __init__(
        self,
        on_error: Callable[[GizmoKey, BaseException, bool], None],
        interval: float = PREVIEW_INTERVAL_S,
    ) -> None:
        self.interval = float(interval)
        self.on_error = on_error
        self._cond = threading.Condition()
        self._pending: dict[GizmoKey, tuple[Callable[[], None], bool]] = {}
        self._deferred: dict[GizmoKey, tuple[float, Callable[[], None]]] = {}
        self._last: dict[GizmoKey, float] = {}
        self._busy = False
        self._closed = False
        self.sent = 0
        """Edits actually sent to the session (for tests and measurements)."""
        self._thread = threading.Thread(target=self._loop, name="hyperguider-edits", daemon=True)
        self._thread.start()

    def submit(self, key: GizmoKey, fn: Callable[[], None], *, final: bool = False) -> None:
        with self._cond:
            prev = self._pending.get(key)
            self._pending[key] = (fn, final or (prev is not None and prev[1]))
            if final:
                self._last.pop(key, None)
                self._deferred.pop(key, None)
            self._cond.notify_all()

    def defer(self, key: GizmoKey, fn: Callable[[], None], delay: float) -> None:
        """Send `fn` for `key` once `delay` seconds pass with no newer `defer` or final
        `submit` for it (each call restarts the wait)."""
        with self._cond:
            self._deferred[key] = (time.monotonic() + float(delay), fn)
            self._cond.notify_all()

    def flush(self, timeout: float = 5.0) -> bool:
        """Wait until every pending edit was sent (tests, render)."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._pending or self._deferred or self._busy:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(min(left, 0.05))
            return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _loop(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._closed:
                        return
                    now = time.monotonic()
                    due = None
                    wait = None
                    for key, (_, final) in self._pending.items():
                        t = self._last.get(key, -1e9) + (0.0 if final else self.interval)
                        if t <= now:
                            due = key
                            break
                        wait = t - now if wait is None else min(wait, t - now)
                    if due is not None:
                        fn, final = self._pending.pop(due)
                        self._last[due] = now
                        self._busy = True
                        break
                    for key, (t, _) in self._deferred.items():
                        if key in self._pending:
                            continue  # its latest pose goes first
                        if t <= now:
                            due = key
                            break
                        wait = t - now if wait is None else min(wait, t - now)
                    if due is not None:
                        _, fn = self._deferred.pop(due)
                        final = False
                        self._busy = True
                        break
                    self._cond.wait(wait)
            try:
                fn()
                self.sent += 1
            except HyperGuiderError as exc:
                self.on_error(due, exc, final)
            except Exception as exc:  # never let a bad edit stop the pump
                log.exception("edit %s failed", due)
                self.on_error(due, exc, final)
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()


__all__ = ["PREVIEW_INTERVAL_S", "EditPump"]
