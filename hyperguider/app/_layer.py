"""What every drawn layer shares: named scene handles and per-key visibility."""

from __future__ import annotations

import viser


class HandleLayer:
    """Keeps the viser scene nodes of one layer by key, and shows or hides them by key prefix."""

    def __init__(self, server: viser.ViserServer, show: dict[str, bool]) -> None:
        self.server = server
        self.show = dict(show)
        """Visibility per key (the GUI's layer toggles)."""
        self.handles: dict[str, viser.SceneNodeHandle] = {}

    def _put(self, key: str, handle: viser.SceneNodeHandle | None) -> None:
        """Keep `handle` as layer `key`; a node re-added under the same name was already
        replaced by viser, so only a differently named (or dropped) old node is removed."""
        old = self.handles.pop(key, None)
        if old is not None and old is not handle and (handle is None or old.name != handle.name):
            old.remove()
        if handle is not None:
            self.handles[key] = handle

    def set_visible(self, key: str, visible: bool) -> None:
        self.show[key] = bool(visible)
        for name, h in self.handles.items():
            if name.startswith(key):
                h.visible = bool(visible)

    def _remove_handles(self) -> None:
        for h in self.handles.values():
            h.remove()
        self.handles.clear()
