"""What every drawn layer shares: named scene handles and per-toggle visibility."""

from __future__ import annotations

import enum
from typing import ClassVar

import viser


class Layer(enum.StrEnum):
    """The panel's layer toggles (a str enum: the GUI and tests still name them by text)."""

    VOXELS = "voxels"
    STANDABLE = "standable"
    WEIGHTS = "weights"
    ACTIONS = "actions"
    PRIOR = "prior"
    GLOBAL = "global"
    LOCAL = "local"
    FOOTHOLDS = "footholds"
    ROBOT = "robot"
    DRAG_PREVIEW = "drag_preview"
    PASSAGE = "passage"


class HandleLayer:
    """Keeps the viser scene nodes of one layer by key, and shows or hides them by the toggle
    each key is declared to belong to (`PARTS`), not by matching the keys' names."""

    PARTS: ClassVar[dict[str, Layer | None]] = {}
    """Every node key the layer draws, with the toggle that shows it (None: always shown)."""

    def __init__(self, server: viser.ViserServer, show: dict[str, bool]) -> None:
        self.server = server
        self.show: dict[str, bool] = dict(show)
        """Visibility per toggle, keyed by `Layer` (a str, so `show["voxels"]` reads it too)."""
        self.handles: dict[str, viser.SceneNodeHandle] = {}

    def _put(self, key: str, handle: viser.SceneNodeHandle | None) -> None:
        """Keep `handle` as layer `key`; a node re-added under the same name was already
        replaced by viser, so only a differently named (or dropped) old node is removed."""
        if key not in self.PARTS:
            raise KeyError(f"{type(self).__name__} declares no part {key!r}")
        old = self.handles.pop(key, None)
        if old is not None and old is not handle and (handle is None or old.name != handle.name):
            old.remove()
        if handle is not None:
            self.handles[key] = handle

    def set_visible(self, layer: Layer, visible: bool) -> None:
        """Show or hide every node of toggle `layer`."""
        self.show[layer] = bool(visible)
        for key, h in self.handles.items():
            if self.PARTS[key] is layer:
                h.visible = bool(visible)

    def _remove_handles(self) -> None:
        for h in self.handles.values():
            h.remove()
        self.handles.clear()
