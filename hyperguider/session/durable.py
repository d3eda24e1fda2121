"""The Session's durability hooks: the edit journal every accepted edit goes to first, edits
refused during shutdown, a resumed file's whole history, and journal replay. A mixin of
`Session` (core.py), which owns the attributes used here."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from ..errors import SessionError, StorageError
from ..planning.learning import IterationStats
from .delta import apply_delta
from .edits import Edit, EditKind
from .events import EditApplied, EventHub
from .history import EditHistory
from .journal import Journal
from .reader import weights_from_json
from .state import EditState


class JournaledEdits:
    """Mixed into Session; the edit methods call `_check_open` and `_record` under the lock."""

    _lock: threading.RLock
    _journal: Journal | None
    _refusing: str
    _history: EditHistory
    _events: EventHub
    _scheduler: Any

    def _apply(
        self, edit: Edit | Callable[[], Edit], make: Callable[[EditState], EditState]
    ) -> EditState:
        raise NotImplementedError  # Session's

    def _step(self, what: EditKind) -> bool:
        raise NotImplementedError  # Session's

    def reset_weights(self) -> None:
        raise NotImplementedError  # Session's

    def set_weights(self, position, action) -> None:
        raise NotImplementedError  # Session's

    def _check_open(self) -> None:
        """Under the lock: raise when edits are not accepted (closed, shutting down)."""
        self._scheduler.ensure_open()
        if self._refusing:
            raise SessionError(f"edit refused: {self._refusing}")

    def _record(self, mark: tuple | None, record: dict[str, Any]) -> None:
        """Under the lock: append the edit to the journal; when the disk refuses, take the edit
        back (`mark`) and refuse it, so no edit is ever shown that a crash could lose."""
        try:
            self._journal.append(record)
        except StorageError as exc:
            if mark is not None:
                self._history.rollback(mark)
            raise SessionError(f"edit not applied, it could not be journaled: {exc}") from exc

    def attach_journal(self, journal: Journal, before: Callable[[], None] | None = None) -> None:
        """From now on append every accepted edit to `journal` before it becomes visible.
        `before()` runs first with edits held back (the autosaver writes the snapshot that
        names the journal, so no edit falls between the two)."""
        with self._lock:
            self._journal = journal
            try:
                if before is not None:
                    before()
            except BaseException:
                self._journal = None
                raise

    def detach_journal(self) -> Journal | None:
        """Stop journaling; the journal that was attached (or None)."""
        with self._lock:
            journal, self._journal = self._journal, None
            return journal

    def refuse_edits(self, reason: str) -> None:
        """Refuse every edit from now on with `reason` (a shutdown in progress)."""
        with self._lock:
            self._refusing = str(reason) or "edits are closed"

    def resume_history(
        self, undo: tuple[EditState, ...], state: EditState, redo: tuple[EditState, ...],
        iterations: tuple[IterationStats, ...] = (),
    ) -> None:
        """Take over a saved session's whole edit history (current state, undo and redo stacks)
        and its learning run's iterations; one 'resume' change, not itself undoable."""
        with self._lock:
            self._check_open()
            new = self._history.restore(undo, state, redo)
            self._scheduler.history[:] = list(iterations)
            self._scheduler.state_changed()
        self._events.emit(EditApplied(new.version, Edit(EditKind.RESUME)))

    def replay(self, records: list[dict[str, Any]], *, source: str = "journal") -> int:
        """Apply journal records (journal.py) as the edits they were; the number applied. A
        record that does not apply stops the replay with SessionError (earlier ones stay)."""
        for i, rec in enumerate(records):
            where = f"{source}: record {rec.get('seq', i)}"
            op = rec.get("op")
            if op == "edit":
                what, d = str(rec.get("what", "edit")), rec.get("delta")
                try:
                    edit = Edit.from_text(what)
                except ValueError:
                    raise SessionError(f"{where}: unknown edit {what[:60]!r}") from None
                self._apply(edit, lambda s, d=d, w=where: apply_delta(s, d, where=w))
            elif op in ("undo", "redo"):
                if not self._step(EditKind(op)):
                    raise SessionError(f"{where}: nothing to {op}")
            elif op == "weights" and rec.get("what") == "reset_weights":
                self.reset_weights()
            elif op == "weights":
                self.set_weights(*weights_from_json(rec, where))
            else:
                raise SessionError(f"{where}: unknown operation {op!r}")
        return len(records)


__all__ = ["JournaledEdits"]
