"""The drag preview: the global path for a gizmo pose not yet committed, drawn over the last
committed plan (which stays on show until the new one is ready). A preview that finds no path
is said quietly here (a grey line and a small label at the dragged thing), never as an error
notification or an error status."""

from __future__ import annotations

import numpy as np
import viser

from ..session import PreviewReady, SessionSnapshot, Status
from ._layer import HandleLayer, Layer
from ._path_layer import polyline

PREVIEW_OK_COLOR = (0, 170, 200)
"""A found preview path: cyan, distinct from the committed global path's blue."""
PREVIEW_FAIL_COLOR = (150, 150, 150)
"""What a failed preview found (and its label): grey, quiet."""


class PreviewLayer(HandleLayer):
    """Draws the newest `PreviewReady` and takes it away once a commit has caught up."""

    PARTS = {"drag_preview/path": Layer.DRAG_PREVIEW, "drag_preview/label": Layer.DRAG_PREVIEW}

    def __init__(self, server: viser.ViserServer) -> None:
        super().__init__(server, {Layer.DRAG_PREVIEW: True})
        self.shown: PreviewReady | None = None
        """The preview on show (None when none is)."""

    def draw(self, preview: PreviewReady, voxel: float) -> None:
        """Show `preview` (replacing the one on show); a failure gets a label, no alarm."""
        seg = polyline(preview.points)
        color = PREVIEW_OK_COLOR if preview.ok else PREVIEW_FAIL_COLOR
        with self.server.atomic():
            self._put(
                "drag_preview/path",
                self.server.scene.add_line_segments(
                    "/drag_preview/path",
                    seg,
                    color,
                    thickness=voxel * (0.35 if preview.ok else 0.2),
                )
                if len(seg)
                else None,
            )
            label = None
            if not preview.ok and preview.focus is not None:
                label = self.server.scene.add_label(
                    "/drag_preview/label",
                    f"no path from here: {_short(preview.message)}",
                    position=np.asarray(preview.focus, dtype=float) + (0.0, 0.0, 3 * voxel),
                )
            self._put("drag_preview/label", label)
        self.shown = preview

    def clear(self) -> None:
        self._remove_handles()
        self.shown = None


def preview_done(
    preview: PreviewReady | None, snap: SessionSnapshot, drawn_version: int | None, dragging: bool
) -> bool:
    """Whether the preview on show can go: no drag is under way and the commit that followed
    it is on show (a result of a newer edit state), or the planner has stopped without one
    (idle: the drag ended where it began; error: the commit failed, which says so itself)."""
    if preview is None or dragging:
        return False
    if drawn_version is not None and drawn_version > preview.version:
        return True
    return snap.status in (Status.IDLE, Status.ERROR) and (
        snap.state.version > preview.version or snap.result is not None
    )


def _short(message: str, n: int = 60) -> str:
    message = " ".join(message.split())
    return message if len(message) <= n else message[: n - 1] + "…"


__all__ = ["PREVIEW_FAIL_COLOR", "PREVIEW_OK_COLOR", "PreviewLayer", "preview_done"]
