"""The immutable half of a planning world (pinocchio's Model to `WorldData`'s Data): what one
scene and one robot at one voxel size give, before any virtual obstacle. Built once, never
changed afterwards, so any thread may read it: the front ends draw the scene voxels, colour
terrain, combine the prior with learned weights and cast rays through it while the planner
thread updates the `WorldData` beside it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..mapping import (
    GridSpec,
    PositionWeights,
    Standability,
    VoxelGrid,
    standable_cells,
    support_prior,
    voxelize_meshes,
)
from ..pose import Pose
from ..scene import first_hit, top_below
from .footholds import SurfaceQuery


class CombinedPositionWeights:
    """Terrain prior + learned positional weights as one ĥ for A*; `add` goes to the learned map.

    The prior is fixed per world, so its arrays are computed once.
    """

    def __init__(self, prior_keys: np.ndarray, prior_values: np.ndarray, learned: PositionWeights):
        self._pk = prior_keys
        self._pv = prior_values
        self.learned = learned

    def add(self, key, w: float) -> None:
        self.learned.add(key, w)

    def __len__(self) -> int:
        return len(self.learned)

    def to_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Prior and learned entries side by side; A* adds up duplicate keys."""
        lk, lv = self.learned.to_arrays()
        if len(lk) == 0:
            return self._pk, self._pv
        return np.concatenate([self._pk, lk]), np.concatenate([self._pv, lv])


@dataclass(frozen=True)
class _BaseMaps:
    """The obstacle-free maps of one (scene, robot, voxel size), shared by the worlds on them."""

    spec: GridSpec
    grid: object  # VoxelGrid
    standable: np.ndarray
    prior_keys: np.ndarray
    prior_values: np.ndarray
    params: Standability
    scene: object
    """The Scene these maps were built from (held, so that its id cannot be reused)."""
    robot: object


_BASE_CACHE: dict[tuple, _BaseMaps] = {}
_BASE_LOCK = threading.Lock()


def planning_grid(scene, params: Standability, voxel_size: float) -> GridSpec:
    """The grid a world plans on: the scene's bounds with room above the highest surface for
    the trunk and its clearance, shifted half a voxel down so that floors and step tops at
    multiples of the voxel size lie inside a voxel rather than on a boundary (where a
    conservative voxelizer would mark the layers on both sides): every surface is then off by
    at most half a voxel."""
    lo, hi = scene.bounds()
    hi = hi + np.array([0.0, 0.0, params.h_max + params.clearance + voxel_size])
    spec = GridSpec.covering(lo, hi, voxel_size)
    return GridSpec(
        (spec.origin[0], spec.origin[1], spec.origin[2] - voxel_size / 2),
        voxel_size,
        (spec.shape[0], spec.shape[1], spec.shape[2] + 1),
    )


def _base_maps(scene, robot, voxel_size: float) -> _BaseMaps:
    # Keyed by object identity: the entry holds the scene and robot, so their ids stay theirs,
    # and a second Session on the same loaded scene (tests, the app's switcher) skips the build.
    key = (id(scene), id(robot), round(float(voxel_size), 9))
    with _BASE_LOCK:
        hit = _BASE_CACHE.get(key)
        if hit is not None and hit.scene is scene and hit.robot is robot:
            return hit
    params: Standability = robot.standability(voxel_size)
    spec = planning_grid(scene, params, voxel_size)
    names = scene.terrain_names()
    grid = voxelize_meshes(
        [m.mesh for m in scene.meshes],
        voxel_size,
        terrains=[names.index(m.terrain) for m in scene.meshes],
        fill=[m.fill for m in scene.meshes],
        spec=spec,
    )
    assert grid.terrain is not None  # voxelize_meshes labels cells when given terrains
    standable = standable_cells(grid.occupied, spec, params)
    costs = np.array([scene.terrains[n].cost for n in names], dtype=float)
    pk, pv = support_prior(grid.occupied, grid.terrain, standable, costs)
    for arr in (standable, pk, pv, grid.occupied, grid.terrain):
        arr.setflags(write=False)
    base = _BaseMaps(spec, grid, standable, pk, pv, params, scene, robot)
    with _BASE_LOCK:
        if len(_BASE_CACHE) > 8:
            _BASE_CACHE.clear()
        _BASE_CACHE[key] = base
    return base


@dataclass(frozen=True, eq=False)
class WorldModel:
    """Scene, robot, grid, obstacle-free voxels and standable cells, terrain prior and the
    surface query of one (scene, robot, voxel size). Its arrays are read-only."""

    scene: object
    robot: object
    voxel_size: float
    spec: GridSpec
    standability: Standability
    grid: VoxelGrid
    """The scene's voxels (occupancy and terrain index), without obstacles."""
    standable: np.ndarray
    """(nx, ny, nz) bool standable cells without obstacles."""
    prior_keys: np.ndarray
    prior_values: np.ndarray
    mesh: object
    """The scene's combined trimesh (rays, surfaces, the collision BVH)."""
    surface: SurfaceQuery

    @classmethod
    def build(cls, scene, robot, voxel_size: float | None = None, surface=None) -> WorldModel:
        """The model of `scene` for `robot`; `surface()`, when given, returns the scene's
        `(mesh, SurfaceQuery)` (built on another thread while this one voxelizes)."""
        size = float(voxel_size or scene.voxel_size)
        base = _base_maps(scene, robot, size)
        mesh, query = surface() if surface is not None else scene_surface(scene)
        return cls(
            scene,
            robot,
            size,
            base.spec,
            base.params,
            base.grid,
            base.standable,
            base.prior_keys,
            base.prior_values,
            mesh,
            query,
        )

    def weights_for_search(self, learned: PositionWeights) -> CombinedPositionWeights:
        """The terrain prior plus `learned` as one ĥ (what A* and the weight layer use)."""
        return CombinedPositionWeights(self.prior_keys, self.prior_values, learned)

    def prior_count(self) -> int:
        return len(self.prior_keys)

    def needs(self):
        """What this robot needs of the free space on this grid (`BodyNeeds`)."""
        from .passability import robot_needs

        return robot_needs(self.robot, self.standability, self.spec)

    def seat(self, pose: Pose) -> Pose:
        """The pose with its trunk at the robot's standing height above the surface under it
        (scene files give poses for one robot; another robot stands higher or lower)."""
        p = pose.xyz
        z = self.surface.height_below(p[None] + [0.0, 0.0, 0.05], 1.5)[0]
        if not np.isfinite(z):
            return pose
        return Pose((p[0], p[1], float(z) + self.robot.standing_height), pose.yaw)

    def scene_hit(self, origin, direction) -> np.ndarray | None:
        """Where a ray first meets the scene (a click, the camera's view centre), or None."""
        return first_hit(self.mesh, origin, direction)

    def ground_below(self, xy) -> float:
        """Height of the highest scene surface below (x, y); the scene's floor when none."""
        lo, hi = self.scene.bounds()
        z = top_below(self.mesh, xy, float(hi[2]) + 1.0)
        return float(lo[2]) if z is None else z


def scene_surface(scene) -> tuple[object, SurfaceQuery]:
    """The scene's combined mesh and the surface query on it."""
    mesh = scene.combined_mesh()
    return mesh, SurfaceQuery(mesh)


__all__ = ["CombinedPositionWeights", "WorldModel", "planning_grid", "scene_surface"]
