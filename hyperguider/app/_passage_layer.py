"""The narrowest passage of the path on show, the place that separates start and goal, or the
passage learning declared impassable: a marker in the scene and one line under the status
summary.

Measured on the draw thread from the scene's own (read-only) voxels and the snapshot's
obstacle boxes, never from the occupancy the planner thread edits."""

from __future__ import annotations

import numpy as np
import viser

from ..planning.passability import passages_with_boxes
from ..planning.separation import place_in
from ..session import SessionSnapshot, Status, verdict_in_force
from ._layer import HandleLayer, Layer

COLOR = (230, 120, 20)


class PassageLayer(HandleLayer):
    """One marker: the narrowest place of the current result, or the separating place named
    by a 'cannot be reached' error."""

    PARTS = {"passage/marker": Layer.PASSAGE, "passage/label": Layer.PASSAGE}

    def __init__(self, server: viser.ViserServer) -> None:
        super().__init__(server, {Layer.PASSAGE: True})
        self._key: tuple | None = None
        self.line = ""
        """Markdown line for the status panel ('' when there is nothing to say)."""

    def clear(self) -> None:
        self._remove_handles()
        self._key, self.line = None, ""

    def update(self, snap: SessionSnapshot, world) -> str:
        """Bring the marker and `line` up to date with `snap`; returns `line`. `world`: the
        session's `WorldModel` (the boxes come from the snapshot)."""
        result = snap.result
        current = result is not None and result.version == snap.state.version
        key = (snap.status, snap.detail, id(result) if current else None, id(world))
        if key == self._key:
            return self.line
        self._remove_handles()
        self._key, self.line = key, ""
        verdict = verdict_in_force(result, snap.state.version)
        if verdict is not None:  # the next edit makes the result stale, and clears it
            self.line = f"⛔ {verdict.text}"
            self._marker(world, verdict.position, "no way through")
        elif snap.status == Status.ERROR:
            xy = place_in(snap.detail)
            if xy is not None:
                self._marker(world, np.array([xy[0], xy[1], np.nan]), "what separates them")
        elif current and result is not None:
            cells = result.global_cells()
            if cells is not None and len(cells):
                found = passages_with_boxes(
                    world.grid.occupied, world.spec, world.standability,
                    [box for _, box in snap.state.obstacles], cells, k=1,
                )  # fmt: skip
                if found:
                    p = found[0]
                    self.line = f"narrowest passage {p.text(world.needs())}"
                    self._marker(world, p.position, f"{p.width:.2f} m wide")
        return self.line

    def _marker(self, world, position: np.ndarray, label: str) -> None:
        p = np.asarray(position, dtype=float).copy()
        if not np.isfinite(p[2]):  # on the floor under (x, y), from the top of the map
            top = float(world.spec.upper[2])
            drop = top - world.spec.origin[2]
            z = world.surface.height_below(np.array([[p[0], p[1], top]]), drop)
            p[2] = float(z[0]) + world.robot.standing_height if np.isfinite(z[0]) else 0.0
        node = self.server.scene.add_icosphere(
            "/passage/marker", radius=0.06, color=COLOR, position=tuple(p)
        )
        text = self.server.scene.add_label("/passage/label", label, position=tuple(p + [0, 0, 0.2]))
        for name, handle in (("passage/marker", node), ("passage/label", text)):
            handle.visible = self.show["passage"]
            self._put(name, handle)


__all__ = ["PassageLayer"]
