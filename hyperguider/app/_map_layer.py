"""The mapping layers: occupied voxels, standable cells, the positional weight heatmap and the
action weights. Each is one instanced draw call, so 200k voxels stay interactive."""

from __future__ import annotations

import numpy as np
import trimesh
import viser

from ..mapping import ACTIONS, NO_TERRAIN, GridSpec, box_voxels
from ._colormap import colormap, legend_html
from ._layer import HandleLayer

MAX_INSTANCES = 400_000
"""More instances than this are thinned out evenly (the browser would crawl otherwise)."""

_OBSTACLE_COLOR = (235, 140, 40)


def surface_cells(occupied: np.ndarray) -> np.ndarray:
    """(N, 3) indices of occupied cells with at least one free face neighbour (the visible ones)."""
    occ = np.asarray(occupied, dtype=bool)
    pad = np.pad(occ, 1, constant_values=False)
    inner = np.ones_like(occ)
    c = pad[1:-1, 1:-1, 1:-1]
    for axis in range(3):
        for shift in (-1, 1):
            inner &= np.roll(pad, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    return np.argwhere(c & ~inner)


MAX_BOXES = 50_000
"""Above this many scene voxels the voxel map is drawn as a point cloud instead of boxes."""


def _thin(n: int) -> np.ndarray:
    if n <= MAX_INSTANCES:
        return np.arange(n)
    return np.linspace(0, n - 1, MAX_INSTANCES).astype(np.int64)


def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    return np.asarray(box.vertices, np.float32), np.asarray(box.faces, np.uint32)


def _instances(server, name, positions, colors, scale, visible, opacity=None):
    v, f = _unit_box()
    n = len(positions)
    scales = np.broadcast_to(np.asarray(scale, np.float32), (n, 3)) if n else np.zeros((0, 3))
    return server.scene.add_batched_meshes_simple(
        name,
        v,
        f,
        batched_wxyzs=np.tile(np.array([1, 0, 0, 0], np.float32), (n, 1)),
        batched_positions=np.asarray(positions, np.float32).reshape(-1, 3),
        batched_scales=np.ascontiguousarray(scales, dtype=np.float32),
        batched_colors=colors,
        opacity=opacity,
        flat_shading=True,
        cast_shadow=False,
        receive_shadow=False,
        lod="off",
        visible=visible,
    )


class MapLayer(HandleLayer):
    """Voxels (scene + virtual obstacles), standable cells and the learned weights."""

    def __init__(self, server: viser.ViserServer) -> None:
        super().__init__(
            server, {"voxels": False, "standable": False, "weights": True, "actions": True}
        )
        self.include_prior = False
        self.counts: dict[str, int] = {}
        self.weight_range = (0.0, 0.0)
        self.action_range = (0.0, 0.0)
        self._obstacles_drawn: tuple | None = None

    # ------------------------------------------------------------------ helpers
    def clear(self) -> None:
        self._remove_handles()
        self.counts.clear()
        self._obstacles_drawn = None

    # ------------------------------------------------------------------ layers
    def draw_voxels(self, world, scene) -> None:
        """Scene voxels coloured by terrain; done once per world (the base map never changes)."""
        spec = world.spec
        cells = surface_cells(world.voxels.base)
        cells = cells[_thin(len(cells))]
        names = scene.terrain_names()
        palette = np.array(
            [scene.terrains[n].color for n in names] + [(150, 150, 150)] * (256 - len(names)),
            dtype=np.uint8,
        )
        terrain = world.voxels.terrain
        ids = terrain[tuple(cells.T)] if terrain is not None else np.full(len(cells), NO_TERRAIN)
        colors = palette[ids] if len(cells) else np.zeros((0, 3), np.uint8)
        self.counts["voxels"] = len(cells)
        s = spec.voxel_size * 0.92
        if len(cells) > MAX_BOXES:
            # Past this many, twelve triangles a voxel make frames slow (seconds in software
            # WebGL): one square sprite per voxel keeps large maps interactive.
            handle = self.server.scene.add_point_cloud(
                "/map/voxels",
                spec.index_to_world(cells).astype(np.float32),
                colors,
                point_size=float(spec.voxel_size),
                point_shape="square",
                precision="float32",
                visible=self.show["voxels"],
            )
        else:
            handle = _instances(
                self.server,
                "/map/voxels",
                spec.index_to_world(cells),
                colors,
                (s, s, s),
                self.show["voxels"],
            )
        self._put("voxels", handle)

    def draw_obstacle_voxels(self, world, obstacles: tuple) -> None:
        """The voxels the virtual boxes occupy, from the boxes themselves (no shared arrays)."""
        if obstacles == self._obstacles_drawn:
            return
        self._obstacles_drawn = obstacles
        spec = world.spec
        chunks = []
        for _, box in obstacles:
            hit = box_voxels(box, spec)
            if hit is None:
                continue
            region, mask = hit
            lo = np.array([sl.start for sl in region], dtype=np.int64)
            chunks.append(np.argwhere(mask) + lo)
        cells = np.concatenate(chunks) if chunks else np.zeros((0, 3), np.int64)
        cells = np.unique(cells, axis=0) if len(cells) else cells
        self.counts["voxels_obstacles"] = len(cells)
        s = spec.voxel_size * 0.92
        self._put(
            "voxels_obstacles",
            _instances(
                self.server,
                "/map/voxels_obstacles",
                spec.index_to_world(cells),
                _OBSTACLE_COLOR,
                (s, s, s),
                self.show["voxels"],
            ),
        )

    def draw_standable(self, spec: GridSpec, standable: np.ndarray) -> None:
        """The standable cells as published in a session snapshot (never the world's own
        array, which the planner thread updates in place)."""
        cells = np.argwhere(standable)
        cells = cells[_thin(len(cells))]
        self.counts["standable"] = len(cells)
        self._put(
            "standable",
            self.server.scene.add_point_cloud(
                "/map/standable",
                spec.index_to_world(cells).astype(np.float32),
                colors=(40, 180, 170),
                point_size=spec.voxel_size * 0.35,
                point_shape="circle",
                precision="float32",
                visible=self.show["standable"],
            ),
        )

    def draw_weights(self, world, position_weights: tuple[np.ndarray, np.ndarray]) -> str:
        """Heatmap of ĥ (learned, plus the terrain prior when asked); returns the legend HTML."""
        keys, values = position_weights
        if self.include_prior:
            from ..mapping import PositionWeights

            keys, values = world.weights_for_search(
                PositionWeights.from_arrays(keys, values)
            ).to_arrays()
        keys = np.asarray(keys, dtype=np.int64).reshape(-1, 3)
        values = np.asarray(values, dtype=float).reshape(-1)
        ok = np.isfinite(values)
        keys, values = keys[ok], values[ok]
        self.counts["weights"] = len(keys)
        spec = world.spec
        vs = spec.voxel_size
        lo, hi = (float(values.min()), float(values.max())) if len(values) else (0.0, 0.0)
        self.weight_range = (lo, hi)
        self._put(
            "weights",
            _instances(
                self.server,
                "/map/weights",
                spec.index_to_world(keys),
                colormap(values, lo, hi),
                (vs * 0.9, vs * 0.9, vs * 0.25),
                self.show["weights"],
                opacity=0.85,
            ),
        )
        return legend_html(f"positional weight ĥ ({len(keys)} cells)", lo, hi)

    def draw_actions(self, world, action_weights: tuple[np.ndarray, np.ndarray]) -> str:
        """Each weighted move as an arrow from its cell to its neighbour, coloured by weight."""
        keys, values = action_weights
        keys = np.asarray(keys, dtype=np.int64).reshape(-1, 4)
        values = np.asarray(values, dtype=float).reshape(-1)
        ok = np.isfinite(values) & (keys[:, 3] >= 0) & (keys[:, 3] < len(ACTIONS))
        keys, values = keys[ok], values[ok]
        self.counts["actions"] = len(keys)
        spec = world.spec
        lo, hi = (float(values.min()), float(values.max())) if len(values) else (0.0, 0.0)
        self.action_range = (lo, hi)
        if len(keys) == 0:
            self._put("actions", None)
            return legend_html("action weight f̂ (none yet)", 0.0, 0.0)
        a = spec.index_to_world(keys[:, :3])
        b = spec.index_to_world(keys[:, :3] + ACTIONS[keys[:, 3]])
        points = np.stack([a, a + 0.8 * (b - a)], axis=1).astype(np.float32)
        vs = spec.voxel_size
        self._put(
            "actions",
            self.server.scene.add_arrows(
                "/map/actions",
                points,
                colors=colormap(values, lo, hi),
                shaft_radius=vs * 0.06,
                head_radius=vs * 0.15,
                head_length=vs * 0.3,
                visible=self.show["actions"],
            ),
        )
        return legend_html(f"action weight f̂ ({len(keys)} moves)", lo, hi)
