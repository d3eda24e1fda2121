"""Edits with undo and redo: the current EditState and the two stacks of the ones before and
after it. Plain data, no threads: the Session calls it under its own lock."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import replace

from .state import EditState


class EditHistory:
    """The edit state on show and the states undo and redo lead to (each bounded by `limit`)."""

    def __init__(self, initial: EditState, limit: int = 200) -> None:
        self.state = initial
        """The current edit state; replaced, never mutated."""
        self.limit = int(limit)
        self._undo: deque[EditState] = deque(maxlen=limit)
        self._redo: deque[EditState] = deque(maxlen=limit)

    def stacks(self) -> tuple[tuple[EditState, ...], tuple[EditState, ...]]:
        """(undo, redo), oldest first: what a session file keeps of the history."""
        return tuple(self._undo), tuple(self._redo)

    def restore(self, undo, state: EditState, redo) -> EditState:
        """Replace the whole history (a resumed session file); the newest `limit` entries of
        each stack are kept. Returns the new current state (its version counts on)."""
        self._undo = deque(undo, maxlen=self.limit)
        self._redo = deque(redo, maxlen=self.limit)
        self.state = replace(state, version=self.state.version + 1)
        return self.state

    def mark(self) -> tuple:
        """Everything `rollback` needs to undo the next operation (an edit the journal could
        not record is taken back)."""
        return self.state, tuple(self._undo), tuple(self._redo)

    def rollback(self, mark: tuple) -> None:
        self.state, undo, redo = mark
        self._undo = deque(undo, maxlen=self.limit)
        self._redo = deque(redo, maxlen=self.limit)

    def apply(self, make: Callable[[EditState], EditState]) -> EditState | None:
        """Make the next state from the current one; None (and nothing recorded) when the edit
        changes nothing. Errors raised by `make` leave the history as it was."""
        old = self.state
        new = make(old)
        if new == old:
            return None
        new = replace(new, version=old.version + 1)
        self._undo.append(old)
        self._redo.clear()
        self.state = new
        return new

    def undo(self) -> EditState | None:
        """Go back one edit; None when there is nothing to undo."""
        return self._step(self._undo, self._redo)

    def redo(self) -> EditState | None:
        """Go forward one undone edit; None when there is nothing to redo."""
        return self._step(self._redo, self._undo)

    def _step(self, source: deque[EditState], sink: deque[EditState]) -> EditState | None:
        if not source:
            return None
        target = source.pop()
        sink.append(self.state)
        # Versions only grow, so a result for the state before the undo is never mistaken
        # for one of the state after it.
        self.state = replace(target, version=self.state.version + 1)
        return self.state


__all__ = ["EditHistory"]
