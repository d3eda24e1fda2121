"""The edit log: how an edit becomes the session's, durably and atomically.

`EditLog` is a component of `Session` (core.py), reached as `session.edits`. It is given what it
works on (the session's lock, its `EditHistory`, the `Scheduler` and the event hub's `emit`),
never the Session itself. Every edit goes through `apply` (or `step`, `replace_weights`): the
new state is made from the current one under the lock, appended to the edit journal when one is
attached, published, and the planner is told. The journal, refusing edits during shutdown, a
resumed file's whole history and journal replay live here too.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import partial
from typing import Any

from ..errors import InvalidPoseError, SessionError, StorageError
from ..mapping import ActionWeights, PositionWeights
from ..planning.learning import IterationStats
from .delta import apply_delta, delta
from .edits import Edit, EditKind
from .events import EditApplied, Event
from .fileformat import JournalMark, weights_json
from .history import EditHistory
from .journal import Journal
from .reader import weights_from_json
from .scheduler import Scheduler
from .state import EditState

Make = Callable[[EditState], EditState]
"""Builds the next edit state from the current one (called under the lock)."""


class EditLog:
    """Applies edits atomically, journals them first, refuses them while shutting down, and
    replays journal records. Thread-safe: every method takes the session's lock."""

    def __init__(
        self,
        lock: threading.RLock,
        history: EditHistory,
        scheduler: Scheduler,
        emit: Callable[[Event], None],
    ) -> None:
        self._lock = lock
        self._history = history
        self._scheduler = scheduler
        self._emit = emit
        self._journal: Journal | None = None
        self._refusing = ""  # why edits are refused ('' while they are accepted)

    # ================================================================== applying edits
    def apply(self, edit: Edit | Callable[[], Edit], make: Make) -> EditState:
        """Build the next edit state from the current one, journal it, publish it, replan;
        the state after it (the current one when `make` changes nothing). `edit` is a
        callable when the record names an id that `make` creates (add_*)."""
        with self._lock:
            self._check_open()
            mark, old = self._history.mark(), self._history.state
            new = self._history.apply(make)
            if new is None:
                return self._history.state
            done = edit if isinstance(edit, Edit) else edit()
            self._record(mark, {"op": "edit", "what": done.text, "delta": delta(old, new)})
            self._scheduler.state_changed()
        self._emit(EditApplied(new.version, done))
        return new

    def preview(self, what: str, make: Make, focus) -> int:
        """Plan the global path for an edit without making it (a drag in progress): no new
        edit state, no history entry, no learning; the answer is a `PreviewReady` event, and
        a failure is said there quietly. Returns the preview's sequence number."""
        with self._lock:
            self._scheduler.ensure_open()
            try:
                proposed = make(self._history.state)
            except (SessionError, InvalidPoseError) as exc:  # e.g. the box was deleted meanwhile
                return self._scheduler.previews.failed(what, str(exc), focus)
            return self._scheduler.previews.request(proposed, what, focus)

    def step(self, kind: EditKind) -> bool:
        """Undo (`EditKind.UNDO`) or redo one edit; False when there is nothing to step to."""
        with self._lock:
            self._check_open()
            mark = self._history.mark()
            new = self._history.undo() if kind is EditKind.UNDO else self._history.redo()
            if new is None:
                return False
            self._record(mark, {"op": kind.value})
            self._scheduler.state_changed()
        self._emit(EditApplied(new.version, Edit(kind)))
        return True

    def replace_weights(
        self, position: PositionWeights, action: ActionWeights, kind: EditKind
    ) -> None:
        """New committed weights (`EditKind.SET_WEIGHTS`), or none (`RESET_WEIGHTS`, which
        also forgets the learning run's iterations); replans."""
        clear = kind is EditKind.RESET_WEIGHTS
        with self._lock:
            self._check_open()
            record: dict[str, Any] = {"op": "weights", "what": kind.value}
            if not clear:
                record["position"] = weights_json(position)
                record["action"] = weights_json(action)
            self._record(None, record)
            if clear:
                self._scheduler.history.clear()
            self._scheduler.replace_weights(position, action)
            version = self._history.state.version
        self._emit(EditApplied(version, Edit(kind)))

    def _check_open(self) -> None:
        """Under the lock: raise when edits are not accepted (closed, shutting down)."""
        self._scheduler.ensure_open()
        if self._refusing:
            raise SessionError(f"edit refused: {self._refusing}")

    def _record(self, mark: tuple | None, record: dict[str, Any]) -> None:
        """Under the lock: append the edit to the journal, if any; when the disk refuses, take
        the edit back (`mark`) and refuse it, so no edit is ever shown that a crash could lose."""
        if self._journal is None:
            return
        try:
            self._journal.append(record)
        except StorageError as exc:
            if mark is not None:
                self._history.rollback(mark)
            raise SessionError(f"edit not applied, it could not be journaled: {exc}") from exc

    # ================================================================== durability
    @property
    def journal(self) -> Journal | None:
        """The attached edit journal (None when edits are not journaled)."""
        return self._journal

    def mark(self) -> JournalMark | None:
        """Under the lock: which journal record a snapshot taken now includes (None when no
        journal is attached)."""
        journal = self._journal
        return None if journal is None else JournalMark(journal.id, journal.seq)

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

    def refuse(self, reason: str) -> None:
        """Refuse every edit from now on with `reason` (a shutdown in progress)."""
        with self._lock:
            self._refusing = str(reason) or "edits are closed"

    def resume(
        self,
        undo: tuple[EditState, ...],
        state: EditState,
        redo: tuple[EditState, ...],
        iterations: tuple[IterationStats, ...] = (),
    ) -> None:
        """Take over a saved session's whole edit history (current state, undo and redo stacks)
        and its learning run's iterations; one 'resume' change, not itself undoable."""
        with self._lock:
            self._check_open()
            new = self._history.restore(undo, state, redo)
            self._scheduler.history[:] = list(iterations)
            self._scheduler.state_changed()
        self._emit(EditApplied(new.version, Edit(EditKind.RESUME)))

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
                self.apply(edit, partial(apply_delta, d=d, where=where))
            elif op in ("undo", "redo"):
                if not self.step(EditKind(op)):
                    raise SessionError(f"{where}: nothing to {op}")
            elif op == "weights" and rec.get("what") == EditKind.RESET_WEIGHTS.value:
                self.replace_weights(PositionWeights(), ActionWeights(), EditKind.RESET_WEIGHTS)
            elif op == "weights":
                position, action = weights_from_json(rec, where)
                self.replace_weights(position, action, EditKind.SET_WEIGHTS)
            else:
                raise SessionError(f"{where}: unknown operation {op!r}")
        return len(records)


__all__ = ["EditLog", "Make"]
