"""Virtual obstacle boxes on top of a scene's voxels, edited incrementally.

The operator places, drags and deletes boxes while the planner runs, so an edit must touch only
the voxels near the box: each voxel keeps a count of the boxes covering it (overlapping boxes
stay correct when one is removed) and `occupied = scene | count > 0` is refreshed only in the
edited region, which every edit returns so standable cells can be recomputed there alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hyperguider.errors import MapError
from hyperguider.mapping.grid import GridSpec
from hyperguider.mapping.voxels import Region, VoxelGrid

# Boxes must overlap a voxel by more than this fraction of a voxel to occupy it, so a box whose
# face lies exactly on a voxel boundary does not spill into the next layer.
_TOL = 1e-7
_MAX_OVERLAP = 255
"""Obstacle boxes that may cover one voxel (the per-voxel count is one byte)."""


@dataclass(frozen=True)
class BoxObstacle:
    """A virtual obstacle: a box turned by `yaw` about the world z axis."""

    center: tuple[float, float, float]
    """World position of the box centre (m)."""
    size: tuple[float, float, float]
    """Full edge lengths along the box's own x, y and the world z (m), all > 0."""
    yaw: float = 0.0
    """Rotation about world z (rad)."""

    def __post_init__(self) -> None:
        try:
            center = tuple(float(v) for v in self.center)
            size = tuple(float(v) for v in self.size)
            yaw = float(self.yaw)
        except (TypeError, ValueError) as exc:
            raise MapError(f"obstacle center, size and yaw must be numbers: {exc}") from None
        if len(center) != 3 or len(size) != 3:
            raise MapError(
                f"obstacle center and size need 3 values each, got {len(center)} and {len(size)}"
            )
        if not all(math.isfinite(v) for v in (*center, *size, yaw)):
            raise MapError(f"obstacle has non-finite values: center={center} size={size}")
        if min(size) <= 0:
            raise MapError(f"obstacle size must be positive along every axis, got {size}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "yaw", yaw)


def box_voxels(box: BoxObstacle, spec: GridSpec) -> tuple[Region, np.ndarray] | None:
    """The voxels a box overlaps (with positive volume): (region, bool mask over region).

    Exact separating-axis test of the voxel square against the turned rectangle in x, y (the
    z extents are axis-aligned). None when the box misses the grid.
    """
    h = spec.voxel_size
    c = np.asarray(box.center)
    half = np.asarray(box.size) / 2
    cs, sn = math.cos(box.yaw), math.sin(box.yaw)
    ext = np.array(
        [abs(cs) * half[0] + abs(sn) * half[1], abs(sn) * half[0] + abs(cs) * half[1], half[2]]
    )
    lo_w = (c - ext - spec.origin_array) / h
    hi_w = (c + ext - spec.origin_array) / h
    lo = np.maximum(np.floor(lo_w + _TOL).astype(np.int64), 0)
    hi = np.minimum(np.ceil(hi_w - _TOL).astype(np.int64), np.asarray(spec.shape))
    if np.any(lo >= hi):
        return None
    region: Region = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi, strict=True))
    x = spec.origin_array[0] + (np.arange(lo[0], hi[0]) + 0.5) * h - c[0]
    y = spec.origin_array[1] + (np.arange(lo[1], hi[1]) + 0.5) * h - c[1]
    x, y = x[:, None], y[None, :]
    # Projection of the voxel square onto each box axis has half-width h/2 (|cos| + |sin|).
    r = h / 2 * (abs(cs) + abs(sn)) - _TOL * h
    du = np.abs(x * cs + y * sn) < half[0] + r
    dv = np.abs(-x * sn + y * cs) < half[1] + r
    mask = np.broadcast_to((du & dv)[:, :, None], tuple(int(v) for v in hi - lo)).copy()
    return region, mask


def union_region(a: Region | None, b: Region | None) -> Region | None:
    """The smallest index box holding both regions (None stands for nothing)."""
    if a is None:
        return b
    if b is None:
        return a
    return tuple(
        slice(min(p.start, q.start), max(p.stop, q.stop)) for p, q in zip(a, b, strict=True)
    )


class VoxelMap:
    """A scene's voxels plus virtual obstacle boxes, edited incrementally.

    Holds the mutable obstacle state; thread safety is the owner's (the session's) job.
    """

    def __init__(self, base: VoxelGrid) -> None:
        self.spec: GridSpec = base.spec
        # A read-only base (the shared maps' own) needs no defensive copy: 134 MB at 50 m.
        self._base = base.occupied if not base.occupied.flags.writeable else base.occupied.copy()
        if self._base.flags.writeable:
            self._base.setflags(write=False)
        self.terrain = base.terrain
        # One byte a cell (int32 was 0.5 GB on a 50 m building): at most 255 boxes may overlap.
        self._count = np.zeros(self.spec.shape, dtype=np.uint8)
        self._occupied = self._base.copy()
        self._obstacles: dict[int, BoxObstacle] = {}
        self._footprints: dict[int, tuple[Region, np.ndarray] | None] = {}
        self._next_id = 1
        self.last_region: Region | None = None
        """Index region changed by the latest edit (None: nothing changed)."""

    @property
    def base(self) -> np.ndarray:
        """(nx, ny, nz) bool scene voxels, without obstacles (read-only)."""
        return self._base

    @property
    def occupied(self) -> np.ndarray:
        """(nx, ny, nz) bool scene voxels or obstacle voxels: a read-only view that later edits
        change in place, so copy it before handing it to another thread."""
        view = self._occupied.view()
        view.setflags(write=False)
        return view

    @property
    def obstacle_mask(self) -> np.ndarray:
        """(nx, ny, nz) bool voxels covered by at least one obstacle box (a new array)."""
        return self._count > 0

    @property
    def obstacles(self) -> dict[int, BoxObstacle]:
        """The obstacle boxes by id (a copy)."""
        return dict(self._obstacles)

    def grid(self) -> VoxelGrid:
        """The current occupancy (scene and obstacles) as a VoxelGrid snapshot."""
        return VoxelGrid(self.spec, self._occupied.copy(), self.terrain)

    def _apply(self, footprint: tuple[Region, np.ndarray] | None, delta: int) -> Region | None:
        if footprint is None:
            return None
        region, mask = footprint
        count = self._count[region].astype(np.int16) + mask.astype(np.int16) * delta
        if count.max(initial=0) > _MAX_OVERLAP:
            raise MapError(f"more than {_MAX_OVERLAP} obstacle boxes would overlap one voxel")
        self._count[region] = count
        self._occupied[region] = self._base[region] | (count > 0)
        return region

    def _check(self, box: BoxObstacle) -> BoxObstacle:
        if not isinstance(box, BoxObstacle):
            raise MapError(f"expected a BoxObstacle, got {type(box).__name__}")
        return box

    def _known(self, obstacle_id: int) -> None:
        if obstacle_id not in self._obstacles:
            raise MapError(f"no obstacle with id {obstacle_id}")

    def add_obstacle(self, box: BoxObstacle) -> int:
        """Add a box and return its id; `last_region` tells which voxels changed."""
        box = self._check(box)
        footprint = box_voxels(box, self.spec)
        region = self._apply(footprint, +1)
        oid = self._next_id
        self._next_id += 1
        self._obstacles[oid] = box
        self._footprints[oid] = footprint
        self.last_region = region
        return oid

    def update_obstacle(self, obstacle_id: int, box: BoxObstacle) -> Region | None:
        """Move/resize/turn a box; returns the changed region (old and new places)."""
        self._known(obstacle_id)
        box = self._check(box)
        new = box_voxels(box, self.spec)
        old_region = self._apply(self._footprints[obstacle_id], -1)
        try:
            new_region = self._apply(new, +1)
        except MapError:
            self._apply(self._footprints[obstacle_id], +1)  # put the old place back
            raise
        self._obstacles[obstacle_id] = box
        self._footprints[obstacle_id] = new
        self.last_region = union_region(old_region, new_region)
        return self.last_region

    def remove_obstacle(self, obstacle_id: int) -> Region | None:
        """Delete a box; returns the changed region."""
        self._known(obstacle_id)
        self.last_region = self._apply(self._footprints.pop(obstacle_id), -1)
        del self._obstacles[obstacle_id]
        return self.last_region

    def clear_obstacles(self) -> Region | None:
        """Delete every box; returns the changed region."""
        region = None
        for oid in list(self._obstacles):
            region = union_region(region, self.remove_obstacle(oid))
        self.last_region = region
        return region
