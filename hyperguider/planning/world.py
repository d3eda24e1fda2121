"""Everything the planners need to know about one scene for one robot, kept in sync with the
virtual obstacles: the voxel map, standable cells, terrain priors, collision world, surfaces.

A PlanningWorld is mutable and not thread-safe: the session's planner thread owns it and
brings it up to date with `sync_obstacles` before each plan.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..mapping import (
    BoxObstacle,
    GridSpec,
    PositionWeights,
    Standability,
    VoxelMap,
    affected_region,
    standable_cells,
    support_prior,
    union_region,
    voxelize_meshes,
)
from ..pose import Pose
from .footholds import SurfaceQuery
from .global_planner import GlobalPlanner, snap_to_standable
from .guide import CoarseGuide
from .heading_astar import heading_of_yaw
from .local_planner import LocalPlanner, LocalPlannerParams
from .passability import Passage, narrowest_passages, robot_needs
from .separation import Separation, separation

GUIDE_MIN_CELLS = 16_000_000
"""Grids with at least this many cells (a ~20 m building at 5 cm) plan with the coarse guide
of `planning.guide`; smaller ones keep the exact A*, whose cost there is a few ms."""


HEADING_AWARE = False
"""Default of `PlanningWorld.heading_aware`. Off for now: on `corridor` and `trap` (the scenes
where the body's way differs from the disk's) the heading search expands 15-64x the nodes of
the position-only one, ~1 s of CPU (docs/benchmarks.md, "Heading-aware global search"), and
the local planner does not follow the plan's headings yet."""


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
    standable = standable_cells(grid.occupied, spec, params)
    costs = np.array([scene.terrains[n].cost for n in names], dtype=float)
    pk, pv = support_prior(grid.occupied, grid.terrain, standable, costs)
    for arr in (standable, pk, pv, grid.occupied):
        arr.setflags(write=False)
    base = _BaseMaps(spec, grid, standable, pk, pv, params, scene, robot)
    with _BASE_LOCK:
        if len(_BASE_CACHE) > 8:
            _BASE_CACHE.clear()
        _BASE_CACHE[key] = base
    return base


class PlanningWorld:
    """One scene + one robot + the current virtual obstacles, ready to plan on."""

    def __init__(
        self, scene, robot, voxel_size: float | None = None, *, heading_aware: bool | None = None
    ) -> None:
        from ..robot import CollisionWorld

        self.scene = scene
        self.robot = robot
        self.voxel_size = float(voxel_size or scene.voxel_size)
        # The footholds' buckets and the collision BVH need only the mesh: build them on
        # other threads while this one voxelizes (the map kernels release the GIL). The
        # world is ready once the maps and the surface are: global plans need no more, and
        # the first local plan waits for the BVH (4 s for a 1M-triangle building, holding
        # the GIL, so a third thread would not build it sooner).
        surface = _Background(lambda: _surface(scene))
        collision = _Background(lambda: CollisionWorld(surface.result()[0]))
        base = _base_maps(scene, robot, self.voxel_size)
        self.spec: GridSpec = base.spec
        self.standability = base.params
        self.voxels = VoxelMap(base.grid)
        self._standable = base.standable.copy()
        self._prior = (base.prior_keys, base.prior_values)
        big = self._standable.size >= GUIDE_MIN_CELLS
        self._guide = CoarseGuide(self._standable) if big else None
        self.mesh, self.surface = surface.result()
        self._collision = collision
        # session obstacle id -> (voxel map id, box)
        self._obstacles: dict[int, tuple[int, BoxObstacle]] = {}
        self.version = 0
        """Bumped whenever the occupancy or standable cells change."""
        self.heading_aware = HEADING_AWARE if heading_aware is None else bool(heading_aware)
        """Plan globally over (cell, heading) with the body's footprint (`heading_astar`)."""
        self._footprints = None
        _warm_up(robot)

    # ------------------------------------------------------------------ state
    @property
    def collision(self):
        """The scene's CollisionWorld (waits while its BVH is still being built)."""
        return self._collision.result()

    @property
    def standable(self) -> np.ndarray:
        """(nx, ny, nz) bool standable cells with the current obstacles (read-only view)."""
        view = self._standable.view()
        view.setflags(write=False)
        return view

    @property
    def occupied(self) -> np.ndarray:
        return self.voxels.occupied

    def weights_for_search(self, learned: PositionWeights) -> CombinedPositionWeights:
        return CombinedPositionWeights(self._prior[0], self._prior[1], learned)

    def prior_count(self) -> int:
        return len(self._prior[0])

    # ------------------------------------------------------------------ obstacles
    def sync_obstacles(self, obstacles: dict[int, BoxObstacle]) -> bool:
        """Make the maps hold exactly `obstacles` (session id → box), touching only what changed."""
        regions = []
        for oid in [k for k in self._obstacles if k not in obstacles]:
            vid, _ = self._obstacles.pop(oid)
            regions.append(self.voxels.remove_obstacle(vid))
            self.collision.remove_box(str(oid))
        for oid, box in obstacles.items():
            have = self._obstacles.get(oid)
            if have is None:
                vid = self.voxels.add_obstacle(box)
                regions.append(self.voxels.last_region)
                self.collision.add_box(str(oid), box.center, box.size, box.yaw)
                self._obstacles[oid] = (vid, box)
            elif have[1] != box:
                vid, _ = have
                regions.append(self.voxels.update_obstacle(vid, box))
                self.collision.update_box(str(oid), box.center, box.size, box.yaw)
                self._obstacles[oid] = (vid, box)
        if not regions:
            return False
        # One drag is one or two small regions; a session load may bring thousands of boxes:
        # then one recompute over their union beats one per box.
        if len(regions) <= 8:
            for region in regions:
                self._update_standable(region)
        else:
            union = None
            for region in regions:
                union = union_region(union, region)
            self._update_standable(union)
        self.version += 1
        return True

    def _update_standable(self, region) -> None:
        if region is not None:
            standable_cells(
                self.voxels.occupied,
                self.spec,
                self.standability,
                region=region,
                out=self._standable,
            )
            if self._guide is not None:
                self._guide.invalidate(affected_region(region, self.spec, self.standability))

    def obstacle_containing(self, point: np.ndarray) -> int | None:
        """Session id of a synced obstacle box that contains `point`, if any."""
        for oid, (_, box) in self._obstacles.items():
            if box_contains(box, point):
                return oid
        return None

    # ------------------------------------------------------------------ planning helpers
    def seat(self, pose: Pose) -> Pose:
        """The pose with its trunk at the robot's standing height above the surface under it
        (scene files give poses for one robot; another robot stands higher or lower)."""
        p = pose.xyz
        z = self.surface.height_below(p[None] + [0.0, 0.0, 0.05], 1.5)[0]
        if not np.isfinite(z):
            return pose
        return Pose((p[0], p[1], float(z) + self.robot.standing_height), pose.yaw)

    def snap(self, pose: Pose, what: str) -> tuple[int, int, int]:
        return snap_to_standable(self._standable, self.spec, pose.xyz, what=what)

    def footprints(self):
        """The robot's `HeadingFootprints` on this grid (built on first use)."""
        if self._footprints is None:
            from ..mapping.footprint import body_shape, heading_footprints

            shape = body_shape(self.robot)
            self._footprints = heading_footprints(shape, self.spec, self.standability)
        return self._footprints

    def global_planner(self) -> GlobalPlanner:
        if not self.heading_aware:
            return GlobalPlanner(self._standable, self.spec, self._guide, self.separation_clause)
        return GlobalPlanner(
            self._standable, self.spec, self._guide, self.separation_clause,
            footprints=self.footprints(), occupied=self.voxels.occupied,
        )  # fmt: skip
    def needs(self):
        """What this robot needs of the free space on this world's map (`BodyNeeds`)."""
        return robot_needs(self.robot, self.standability, self.spec)

    def separation(self, start, goal) -> Separation:
        """What separates two standable cells no path joins, measured on the current map."""
        return separation(
            self.occupied, self.spec, self.standability, self._standable, start, goal,
            self.needs(),
        )  # fmt: skip

    def separation_clause(self, start, goal) -> str:
        """`separation(...).text`: one clause for the 'cannot be reached' error."""
        return self.separation(start, goal).text

    def narrowest_passages(self, cells: np.ndarray, k: int = 3) -> list[Passage]:
        """The k narrowest places along a path of this world's cells."""
        return narrowest_passages(self.occupied, self.spec, self.standability, cells, k)

    def plan_global(
        self, start: Pose, goal: Pose, learned: PositionWeights | None = None, action_weights=None
    ):
        """One global plan (paper IV.A) between two poses on the current maps, with the terrain
        prior and any learned weights."""
        heading = None
        if self.heading_aware:
            heading = heading_of_yaw(start.yaw, self.footprints().headings)
        return self.global_planner().plan(
            self.snap(start, "start"),
            [self.snap(goal, "goal")],
            position_weights=self.weights_for_search(learned or PositionWeights()),
            action_weights=action_weights,
            start_heading=heading,
        )

    def local_planner(self, params: LocalPlannerParams | None = None) -> LocalPlanner:
        """A local planner with its own robot workspace (one per planning thread)."""
        return LocalPlanner(
            self.robot, self.robot.workspace(), self.collision, self.surface, self.spec, params
        )


def _surface(scene):
    mesh = scene.combined_mesh()
    return mesh, SurfaceQuery(mesh)


class _Background:
    """Run `fn` on a thread now; `result()` waits and returns it or raises what it raised."""

    def __init__(self, fn) -> None:
        self._out: list = []
        self._thread = threading.Thread(target=self._run, args=(fn,), daemon=True)
        self._thread.start()

    def _run(self, fn) -> None:
        try:
            self._out.append((True, fn()))
        except BaseException as exc:  # re-raised on the caller's thread
            self._out.append((False, exc))

    def result(self):
        self._thread.join()
        ok, value = self._out[0]
        if not ok:
            raise value
        return value


_WARM = False


def _warm_up(robot) -> None:
    """Load the compiled kernels (A*, leg IK) now, so the first plan is not charged for it."""
    global _WARM
    if _WARM:
        return
    from .grid_astar import grid_astar

    grid = np.ones((3, 3, 3), dtype=bool)
    grid_astar(grid, (0, 0, 0), (2, 2, 2))
    ws = robot.workspace()
    ws.leg_ik(0, np.asarray(robot.nominal_feet_in_trunk[0]), None)
    _WARM = True


def box_contains(box: BoxObstacle, point: np.ndarray) -> bool:
    """Whether a world point lies inside an oriented obstacle box."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    d = np.asarray(point, dtype=float) - np.asarray(box.center, dtype=float)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return bool(np.all(np.abs(local) <= np.asarray(box.size) / 2))
