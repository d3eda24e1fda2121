"""The planned paths: the global path the local path followed (voxel cells; each replanned
piece in the other of two blues, a dot where it begins), the local path's trunk poses and
footholds, and a faint preview of global plans of the run in progress."""

from __future__ import annotations

import numpy as np
import viser
import viser.transforms as vtf

from ..view import foothold_points
from ._layer import HandleLayer, Layer

GLOBAL_COLOR = (40, 110, 230)
REPLAN_COLOR = (20, 50, 140)
"""Every other replanned piece of the followed global path."""
PREVIEW_COLOR = (150, 180, 235)
TRUNK_COLOR = (240, 120, 30)
LEG_COLORS = np.array([(220, 50, 50), (50, 160, 60), (230, 180, 20), (150, 60, 200)], np.uint8)
"""FL, FR, RL, RR."""


def polyline(points: np.ndarray) -> np.ndarray:
    """(N-1, 2, 3) segments joining consecutive points (viser's line-segment layout)."""
    p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros((0, 2, 3), np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


def followed_segments(pieces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, segments (S, 2, 3), per-segment piece index) of the followed global path in
    world points: each piece joined to the first point of the next."""
    parts = [np.asarray(p, dtype=np.float64).reshape(-1, 3) for p in pieces if len(p)]
    if not parts:
        return np.zeros((0, 3)), np.zeros((0, 2, 3), np.float32), np.zeros(0, np.int64)
    segs, which = [], []
    for k, p in enumerate(parts):
        q = np.vstack([p, parts[k + 1][:1]]) if k + 1 < len(parts) else p
        seg = polyline(q)
        segs.append(seg)
        which.append(np.full(len(seg), k, np.int64))
    return np.vstack(parts), np.concatenate(segs), np.concatenate(which)


class PathLayer(HandleLayer):
    """Draws one PlanResult at a time (all of its parts in one atomic update)."""

    PARTS = {
        "preview": None,  # the run in progress: shown whatever the toggles say
        "global": Layer.GLOBAL,
        "global_replans": Layer.GLOBAL,
        "local_line": Layer.LOCAL,
        "local_poses": Layer.LOCAL,
        "footholds": Layer.FOOTHOLDS,
    }

    def __init__(self, server: viser.ViserServer) -> None:
        super().__init__(server, {Layer.GLOBAL: True, Layer.LOCAL: True, Layer.FOOTHOLDS: True})
        self.drawn_version: int | None = None
        self.global_points = np.zeros((0, 3))
        self.trunk_points = np.zeros((0, 3))

    def clear(self) -> None:
        self._remove_handles()
        self.drawn_version = None
        self.global_points = np.zeros((0, 3))
        self.trunk_points = np.zeros((0, 3))

    def draw_preview(self, points: np.ndarray, voxel: float) -> None:
        """A global plan of the run in progress: drawn thin and pale, never mixed into a result."""
        seg = polyline(points)
        self._put(
            "preview",
            self.server.scene.add_line_segments(
                "/path/preview", seg, PREVIEW_COLOR, thickness=voxel * 0.15
            )
            if len(seg)
            else None,
        )

    def clear_preview(self) -> None:
        self._put("preview", None)

    def draw_result(self, result, spec) -> None:
        """The global path, trunk poses and footholds of one completed result."""
        vs = spec.voxel_size
        followed = getattr(result, "followed", None)
        if followed is not None:
            pieces = followed.pieces
        else:
            pieces = [result.global_plan.cells] if result.global_plan is not None else []
        pieces = [spec.index_to_world(np.asarray(p)) for p in pieces if len(p)]
        self.global_points, seg, which = followed_segments(pieces)
        states = result.states
        self.trunk_points = (
            np.array([s.position for s in states], dtype=float) if states else np.zeros((0, 3))
        )
        colors = np.where((which % 2 == 0)[:, None], GLOBAL_COLOR, REPLAN_COLOR).astype(np.uint8)
        self._put(
            "global",
            self.server.scene.add_line_segments(
                "/path/global",
                seg,
                np.repeat(colors[:, None, :], 2, axis=1),
                thickness=vs * 0.3,
                visible=self.show["global"],
            )
            if len(seg)
            else None,
        )
        joins = np.array([p[0] for p in pieces[1:]], np.float32).reshape(-1, 3)
        self._put(
            "global_replans",
            self.server.scene.add_point_cloud(
                "/path/global_replans",
                joins,
                colors=REPLAN_COLOR,
                point_size=vs * 0.6,
                point_shape="circle",
                precision="float32",
                visible=self.show["global"],
            )
            if len(joins)
            else None,
        )
        seg = polyline(self.trunk_points)
        self._put(
            "local_line",
            self.server.scene.add_line_segments(
                "/path/local_line", seg, TRUNK_COLOR, thickness=vs * 0.2, visible=self.show["local"]
            )
            if len(seg)
            else None,
        )
        if states:
            step = max(1, len(states) // 40)
            picked = states[::step]
            wxyz = np.array([vtf.SO3.from_matrix(np.asarray(s.rotation)).wxyz for s in picked])
            pos = np.array([s.position for s in picked], dtype=np.float32)
            self._put(
                "local_poses",
                self.server.scene.add_batched_axes(
                    "/path/local_poses",
                    batched_wxyzs=wxyz.astype(np.float32),
                    batched_positions=pos,
                    axes_length=vs * 2.0,
                    axes_radius=vs * 0.12,
                    visible=self.show["local"],
                ),
            )
        else:
            self._put("local_poses", None)
        feet, legs = foothold_points(states)
        self._put(
            "footholds",
            self.server.scene.add_point_cloud(
                "/path/footholds",
                feet.astype(np.float32),
                colors=LEG_COLORS[legs],
                point_size=vs * 0.35,
                point_shape="circle",
                precision="float32",
                visible=self.show["footholds"],
            )
            if len(feet)
            else None,
        )
        self.clear_preview()
        self.drawn_version = result.version
