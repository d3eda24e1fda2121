"""The draw scheduler: what needs redrawing, as typed flags, and the one thread that redraws.

Session events arrive on the planner thread and GUI callbacks on viser's pool; both only mark
flags here and return. The draw thread coalesces a burst of marks into one pass."""

from __future__ import annotations

import enum
import logging
import threading
import time
from collections.abc import Callable

log = logging.getLogger(__name__)


class Redraw(enum.Flag):
    """The parts of the view that can be out of date."""

    NONE = 0
    SCENE = enum.auto()
    """Scene meshes, robot model, everything (a new session)."""
    STATE = enum.auto()
    """Gizmos, boxes, waypoints and the panel's edit-state fields."""
    RESULT = enum.auto()
    """The completed path, robot frames, footholds."""
    PREVIEW = enum.auto()
    """A global path planned during the iteration under way."""
    WEIGHTS = enum.auto()
    """The weight heatmaps and their legends."""
    STANDABLE = enum.auto()
    """The standable cells."""
    LAYERS = enum.auto()
    """Lazily drawn maps the operator just turned on."""
    STATUS = enum.auto()
    """Status line and summary."""
    PROGRESS = enum.auto()
    """The progress bar."""
    PLOTS = enum.auto()
    """The per-iteration charts."""
    NOTICES = enum.auto()
    """Queued notifications to send."""
    SAVED = enum.auto()
    """The list of saved sessions."""
    ALL = (
        SCENE
        | STATE
        | RESULT
        | PREVIEW
        | WEIGHTS
        | STANDABLE
        | LAYERS
        | STATUS
        | PROGRESS
        | PLOTS
        | NOTICES
        | SAVED
    )


class DrawScheduler:
    """Collects `mark`s and runs `draw(flags)` on its own thread, one pass at a time."""

    def __init__(self, draw: Callable[[Redraw], None], *, coalesce_s: float = 0.03) -> None:
        self._draw = draw
        self._coalesce_s = coalesce_s
        self._cond = threading.Condition()
        self._dirty = Redraw.NONE
        self._drawing = False
        self._closed = False
        self.passes = 0
        """Completed redraw passes (tests wait on it)."""
        self._thread = threading.Thread(target=self._loop, name="hyperguider-draw", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def mark(self, flags: Redraw) -> None:
        """Ask for `flags` to be redrawn (any thread, returns at once)."""
        with self._cond:
            self._dirty |= flags
            self._cond.notify_all()

    def settled(self) -> bool:
        """Whether nothing is marked and no pass is running."""
        with self._cond:
            return not self._dirty and not self._drawing

    def wait_change(self, timeout: float) -> None:
        """Sleep until the next mark or finished pass (or `timeout`)."""
        with self._cond:
            self._cond.wait(timeout)

    def close(self, timeout: float = 5.0) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._dirty and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
            time.sleep(self._coalesce_s)  # coalesce bursts of events into one redraw
            with self._cond:
                dirty, self._dirty = self._dirty, Redraw.NONE
                self._drawing = True
            try:
                self._draw(dirty)
            except Exception:
                log.exception("redraw failed")
            finally:
                with self._cond:
                    self._drawing = False
                    self.passes += 1
                    self._cond.notify_all()


__all__ = ["DrawScheduler", "Redraw"]
