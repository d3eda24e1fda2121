"""The mapping layers: occupied voxels, standable cells, the positional weight heatmap and the
action weights. Each is one instanced draw call, so 200k voxels stay interactive; the two
layers that grow with learning are capped ("top N", said in their legends), and the action
weights are aggregated to one glyph per cell (docs/operator.md)."""

from __future__ import annotations

import numpy as np
import trimesh
import viser

from ..mapping import ACTIONS, GridSpec, box_voxels
from ..view import colormap, legend_html, surface_cells, voxel_colors
from ._layer import HandleLayer, Layer

MAX_INSTANCES = 400_000
"""More instances than this are thinned out evenly (the browser would crawl otherwise)."""

_OBSTACLE_COLOR = (235, 140, 40)

TOP_ACTION_CELLS = 1_000
"""At most this many action-weight glyphs: the cells with the largest total f̂ are drawn."""
TOP_WEIGHT_CELLS = 5_000
"""At most this many positional-weight cells: those with the largest ĥ are drawn."""


def action_glyphs(
    keys: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Action weights aggregated per cell: (cells (M, 3), total f̂ of the cell's moves (M,),
    the cell's heaviest move as an index into ACTIONS (M,)), heaviest total first."""
    keys = np.asarray(keys, dtype=np.int64).reshape(-1, 4)
    values = np.asarray(values, dtype=float).reshape(-1)
    if len(keys) == 0:
        return np.zeros((0, 3), np.int64), np.zeros(0), np.zeros(0, np.int64)
    cells, inverse = np.unique(keys[:, :3], axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    totals = np.bincount(inverse, weights=values, minlength=len(cells))
    # Heaviest move per cell: sort by (cell, value) and take each cell's last row.
    order = np.lexsort((values, inverse))
    last = np.r_[np.nonzero(np.diff(inverse[order]))[0], len(order) - 1]
    heaviest = np.empty(len(cells), np.int64)
    heaviest[inverse[order[last]]] = keys[order[last], 3]
    rank = np.argsort(-totals, kind="stable")
    return cells[rank], totals[rank], heaviest[rank]


def _rotations_to(directions: np.ndarray) -> np.ndarray:
    """(N, 4) wxyz turning +z onto each (nonzero) direction."""
    d = np.asarray(directions, float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s = np.linalg.norm(axis, axis=1)
    c = d[:, 2]
    angle = np.arctan2(s, c)
    safe = np.where(s > 1e-9, s, 1.0)[:, None]
    axis = np.where(s[:, None] > 1e-9, axis / safe, [1.0, 0.0, 0.0])
    half = angle / 2
    return np.column_stack([np.cos(half), axis * np.sin(half)[:, None]]).astype(np.float32)


def _cone() -> tuple[np.ndarray, np.ndarray]:
    """A unit-height four-sided pyramid along +z centred on its middle: the action glyph
    (points along the cell's heaviest move; 6 triangles, cheap in software WebGL)."""
    cone = trimesh.creation.cone(radius=0.45, height=1.0, sections=4)
    return (
        np.asarray(cone.vertices, np.float32) - np.float32([0, 0, 0.5]),
        np.asarray(cone.faces, np.uint32),
    )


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

    PARTS = {
        "voxels": Layer.VOXELS,
        "voxels_obstacles": Layer.VOXELS,
        "standable": Layer.STANDABLE,
        "weights": Layer.WEIGHTS,
        "actions": Layer.ACTIONS,
    }

    def __init__(self, server: viser.ViserServer) -> None:
        super().__init__(
            server,
            {Layer.VOXELS: False, Layer.STANDABLE: False, Layer.WEIGHTS: True, Layer.ACTIONS: True},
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
    def draw_voxels(self, model, scene) -> None:
        """Scene voxels coloured by terrain; done once per world (the base map never changes).
        `model`: the session's `WorldModel`."""
        spec = model.spec
        cells = surface_cells(model.grid.occupied)
        cells = cells[_thin(len(cells))]
        colors = voxel_colors(scene, model.grid.terrain, cells)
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
        total = len(keys)
        lo, hi = (float(values.min()), float(values.max())) if len(values) else (0.0, 0.0)
        if total > TOP_WEIGHT_CELLS:  # the heaviest cells; the colour scale stays the full one
            top = np.argsort(-values, kind="stable")[:TOP_WEIGHT_CELLS]
            keys, values = keys[top], values[top]
        self.counts["weights"] = len(keys)
        spec = world.spec
        vs = spec.voxel_size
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
        title = f"positional weight ĥ ({total} cells)"
        if total > len(keys):
            title = f"positional weight ĥ (top {len(keys)} of {total} cells)"
        return legend_html(title, lo, hi)

    def draw_actions(self, world, action_weights: tuple[np.ndarray, np.ndarray]) -> str:
        """One cone per cell that has weighted moves, pointing along its heaviest move, sized
        and coloured by the cell's total f̂; the TOP_ACTION_CELLS heaviest cells, as one
        instanced mesh (one arrow per move made the view crawl as weights piled up)."""
        keys, values = action_weights
        keys = np.asarray(keys, dtype=np.int64).reshape(-1, 4)
        values = np.asarray(values, dtype=float).reshape(-1)
        ok = np.isfinite(values) & (keys[:, 3] >= 0) & (keys[:, 3] < len(ACTIONS))
        keys, values = keys[ok], values[ok]
        cells, totals, heaviest = action_glyphs(keys, values)
        n_cells = len(cells)
        lo, hi = (float(totals.min()), float(totals.max())) if n_cells else (0.0, 0.0)
        self.action_range = (lo, hi)
        cells, totals, heaviest = (
            cells[:TOP_ACTION_CELLS],
            totals[:TOP_ACTION_CELLS],
            heaviest[:TOP_ACTION_CELLS],
        )
        self.counts["actions"] = len(cells)
        self.counts["action_moves"] = len(keys)
        if len(cells) == 0:
            self._put("actions", None)
            return legend_html("action weight f̂ (none yet)", 0.0, 0.0)
        spec = world.spec
        vs = spec.voxel_size
        t = np.clip((totals - lo) / (hi - lo), 0.0, 1.0) if hi > lo else np.ones(len(totals))
        size = (vs * (0.35 + 0.55 * np.sqrt(t))).astype(np.float32)
        v, f = _cone()
        self._put(
            "actions",
            self.server.scene.add_batched_meshes_simple(
                "/map/actions",
                v,
                f,
                batched_wxyzs=_rotations_to(ACTIONS[heaviest]),
                batched_positions=spec.index_to_world(cells).astype(np.float32),
                batched_scales=np.repeat(size[:, None], 3, axis=1),
                batched_colors=colormap(totals, lo, hi),
                flat_shading=True,
                cast_shadow=False,
                receive_shadow=False,
                lod="off",
                visible=self.show["actions"],
            ),
        )
        shown = f"{n_cells} cells"
        if n_cells > len(cells):
            shown = f"top {len(cells)} of {n_cells} cells"
        return legend_html(
            f"action weight f̂ per cell, total ({shown}, {len(keys)} moves; "
            "size and colour: the cell's total, cone: its heaviest move)",
            lo,
            hi,
        )
