"""The Session's old names: members that moved into one of its groups (`edits`, `model`) or
into the read model (`snapshot()`). Each old name still works, with a DeprecationWarning that
names the new place (nothing is deprecated silently); docs/architecture.md lists them."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any


class Moved:
    """A Session member that moved to `Session.<group>.<new_name>`, or, with `read`, to what
    `read(session)` returns (`new` then says where, for the warning)."""

    def __init__(
        self,
        group: str,
        new_name: str,
        *,
        read: Callable[[Any], Any] | None = None,
        new: str | None = None,
    ) -> None:
        self.group = group
        self.new_name = new_name
        self.old_name = new_name
        self.read = read
        self.new = new or f"Session.{group}.{new_name}"

    def __set_name__(self, owner: type, name: str) -> None:
        self.old_name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        warnings.warn(
            f"Session.{self.old_name} is deprecated; use {self.new}",
            DeprecationWarning,
            stacklevel=2,
        )
        if self.read is not None:
            return self.read(obj)
        return getattr(getattr(obj, self.group), self.new_name)


def snapshot_status(session: Any) -> tuple[Any, str]:
    """The old `Session.status` pair, from one snapshot."""
    snap = session.snapshot()
    return snap.status, snap.detail


def snapshot_result(session: Any) -> Any:
    """The old `Session.result`, from one snapshot."""
    return session.snapshot().result


__all__ = ["Moved", "snapshot_result", "snapshot_status"]
