"""Everything the planners need to know about one scene for one robot, kept in sync with the
virtual obstacles, split the way pinocchio splits Model and Data:

- `WorldModel` (world_model.py): scene, robot, grid, obstacle-free voxels, terrain prior and
  surface query; frozen after build, so any thread may read it;
- `WorldData` (here): what the virtual obstacles change (occupancy, standable cells, the
  collision boxes, the coarse guide, the version); mutable and not thread-safe: the session's
  planner thread owns it and brings it up to date with `sync_obstacles` before each plan.

A `PlanningWorld` is the pair, with the planner-side helpers (snap, global and local
planners). Front ends never hold one: they read the model and the session's snapshot.
"""

from __future__ import annotations

import threading

import numpy as np

from ..mapping import (
    BoxObstacle,
    GridSpec,
    PositionWeights,
    Standability,
    VoxelMap,
    affected_region,
    standable_cells,
    union_region,
)
from ..pose import Pose
from .global_planner import GlobalPlanner, snap_to_standable
from .guide import CoarseGuide
from .heading_astar import heading_of_yaw
from .learning_rule import passage_probe
from .local_planner import LocalPlanner, LocalPlannerParams, validity_checker
from .passability import Passage, narrowest_passages
from .separation import Separation, separation
from .world_model import CombinedPositionWeights, WorldModel, planning_grid, scene_surface

GUIDE_MIN_CELLS = 16_000_000
"""Grids with at least this many cells (a ~20 m building at 5 cm) plan with the coarse guide
of `planning.guide`; smaller ones keep the exact A*, whose cost there is a few ms."""


HEADING_AWARE = True
"""Default of `PlanningWorld.heading_aware`: the global search knows the body's heading
(issue 21), over (cell, heading) with the footprint checked per heading (`heading_astar`).
Off, it is the position-only search of the paper (`grid_astar`, an isotropic disk).
benchmarks/bench_heading.py compares the two."""


class WorldData:
    """What the virtual obstacles change, on one `WorldModel`: owned by the planner thread."""

    def __init__(self, model: WorldModel, collision) -> None:
        self.model = model
        self.voxels = VoxelMap(model.grid)
        self._standable = model.standable.copy()
        big = self._standable.size >= GUIDE_MIN_CELLS
        self.guide = CoarseGuide(self._standable) if big else None
        self._collision = collision
        # session obstacle id -> (voxel map id, box)
        self._obstacles: dict[int, tuple[int, BoxObstacle]] = {}
        self.version = 0
        """Bumped whenever the occupancy or standable cells change."""

    @property
    def collision(self):
        """The scene's CollisionWorld with the boxes (waits while its BVH is being built)."""
        return self._collision.result()

    @property
    def standable(self) -> np.ndarray:
        """(nx, ny, nz) bool standable cells with the current obstacles (read-only view of the
        array `sync_obstacles` rewrites in place: planner thread only)."""
        view = self._standable.view()
        view.setflags(write=False)
        return view

    @property
    def occupied(self) -> np.ndarray:
        return self.voxels.occupied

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
            model = self.model
            standable_cells(
                self.voxels.occupied,
                model.spec,
                model.standability,
                region=region,
                out=self._standable,
            )
            if self.guide is not None:
                self.guide.invalidate(affected_region(region, model.spec, model.standability))

    def obstacle_containing(self, point: np.ndarray) -> int | None:
        """Session id of a synced obstacle box that contains `point`, if any."""
        for oid, (_, box) in self._obstacles.items():
            if box_contains(box, point):
                return oid
        return None


class PlanningWorld:
    """One scene + one robot + the current virtual obstacles, ready to plan on: a `WorldModel`
    (`model`) and the `WorldData` (`data`) on it, with the planner-side helpers."""

    def __init__(
        self, scene, robot, voxel_size: float | None = None, *, heading_aware: bool | None = None
    ) -> None:
        from ..robot import CollisionWorld

        # The footholds' buckets and the collision BVH need only the mesh: build them on
        # other threads while this one voxelizes (the map kernels release the GIL). The
        # world is ready once the maps and the surface are: global plans need no more, and
        # the first local plan waits for the BVH (4 s for a 1M-triangle building, holding
        # the GIL, so a third thread would not build it sooner).
        surface = _Background(lambda: scene_surface(scene), "hyperguider-surface")
        collision = _Background(lambda: CollisionWorld(surface.result()[0]), "hyperguider-bvh")
        size = float(voxel_size or scene.voxel_size)
        self.model = WorldModel.build(scene, robot, size, surface=surface.result)
        self.data = WorldData(self.model, collision)
        self.heading_aware = HEADING_AWARE if heading_aware is None else bool(heading_aware)
        """Plan globally over (cell, heading) with the body's footprint (`heading_astar`)."""
        self._footprints = None
        _warm_up(robot)
        if self.heading_aware:
            _warm_heading()

    # ------------------------------------------------------------------ the model's parts
    @property
    def scene(self):
        return self.model.scene

    @property
    def robot(self):
        return self.model.robot

    @property
    def voxel_size(self) -> float:
        return self.model.voxel_size

    @property
    def spec(self) -> GridSpec:
        return self.model.spec

    @property
    def standability(self) -> Standability:
        return self.model.standability

    @property
    def mesh(self):
        return self.model.mesh

    @property
    def surface(self):
        return self.model.surface

    # ------------------------------------------------------------------ the data's parts
    @property
    def voxels(self) -> VoxelMap:
        return self.data.voxels

    @property
    def collision(self):
        """The scene's CollisionWorld with the boxes (waits while its BVH is being built)."""
        return self.data.collision

    @property
    def standable(self) -> np.ndarray:
        """The live standable cells (read-only view; planner thread only)."""
        return self.data.standable

    @property
    def occupied(self) -> np.ndarray:
        return self.data.occupied

    @property
    def version(self) -> int:
        return self.data.version

    def sync_obstacles(self, obstacles: dict[int, BoxObstacle]) -> bool:
        return self.data.sync_obstacles(obstacles)

    def obstacle_containing(self, point: np.ndarray) -> int | None:
        return self.data.obstacle_containing(point)

    def weights_for_search(self, learned: PositionWeights) -> CombinedPositionWeights:
        return self.model.weights_for_search(learned)

    def prior_count(self) -> int:
        return self.model.prior_count()

    # ------------------------------------------------------------------ planning helpers
    def seat(self, pose: Pose) -> Pose:
        return self.model.seat(pose)

    def snap(self, pose: Pose, what: str) -> tuple[int, int, int]:
        return snap_to_standable(self.data._standable, self.spec, pose.xyz, what=what)

    def footprints(self):
        """The robot's `HeadingFootprints` on this grid (built on first use)."""
        if self._footprints is None:
            from ..mapping.footprint import body_shape, heading_footprints

            shape = body_shape(self.robot)
            self._footprints = heading_footprints(shape, self.spec, self.standability)
        return self._footprints

    def global_planner(self) -> GlobalPlanner:
        standable, guide = self.data._standable, self.data.guide
        if not self.heading_aware:
            return GlobalPlanner(standable, self.spec, guide, self.separation_clause)
        return GlobalPlanner(
            standable, self.spec, guide, self.separation_clause,
            footprints=self.footprints(), occupied=self.voxels.occupied,
            narrowest=self.narrowest_clause, blocked=self.blocked_verdict,
        )  # fmt: skip

    def needs(self):
        """What this robot needs of the free space on this world's map (`BodyNeeds`)."""
        return self.model.needs()

    def separation(self, start, goal) -> Separation:
        """What separates two standable cells no path joins, measured on the current map."""
        return separation(
            self.occupied, self.spec, self.standability, self.data._standable, start, goal,
            self.needs(),
        )  # fmt: skip

    def separation_clause(self, start, goal) -> str:
        """`separation(...).text`: one clause for the 'cannot be reached' error."""
        return self.separation(start, goal).text

    def narrowest_clause(self, cells: np.ndarray) -> str:
        """The narrowest place along a path of cells, as `Passage.text` says it."""
        tight = self.narrowest_passages(cells, 1)
        return tight[0].text(self.needs()) if tight else "none measured"

    def blocked_verdict(self, cells: np.ndarray):
        """The impassable verdict for a body that fits nowhere along the disk's way `cells`:
        its narrowest place, measured (`blocked.blocked_verdict`; None: nothing measured)."""
        from .blocked import blocked_verdict

        tight = self.narrowest_passages(cells, 1)
        return blocked_verdict(
            tight[0] if tight else None, self.needs(), self.footprints().headings
        )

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
        prm = params or LocalPlannerParams()
        ws = self.robot.workspace()
        checker = validity_checker(self.robot, ws, self.collision, prm)
        probe = passage_probe(lambda: self.occupied, self.spec, self.standability, self.needs())
        return LocalPlanner(
            self.robot, ws, self.collision, self.surface, self.spec, prm,
            checker=checker, probe=probe,
        )  # fmt: skip


class _Background:
    """Run `fn` on a thread now; `result()` waits and returns it or raises what it raised."""

    def __init__(self, fn, name: str) -> None:
        self._out: list = []
        self._thread = threading.Thread(target=self._run, args=(fn,), name=name, daemon=True)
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
    # A writable copy, as the planner's targets are: a read-only one is a kernel build of its own
    ws.leg_ik(0, np.array(robot.nominal_feet_in_trunk[0]), None)
    _WARM = True


_HEADING_WARM: threading.Thread | None = None


def _warm_heading() -> threading.Thread:
    """Load the heading search's kernels on a background thread, once per process: the
    operator's first plan then finds them loaded (numba's compiler lock makes a plan that
    comes sooner wait for the load, not repeat it). Not at import: CLI commands that never
    plan would pay for it."""
    global _HEADING_WARM
    if _HEADING_WARM is None:
        from .heading_astar import warm_kernels

        _HEADING_WARM = threading.Thread(
            target=warm_kernels, name="hyperguider-heading-warm", daemon=True
        )
        _HEADING_WARM.start()
    return _HEADING_WARM


def box_contains(box: BoxObstacle, point: np.ndarray) -> bool:
    """Whether a world point lies inside an oriented obstacle box."""
    c, s = np.cos(box.yaw), np.sin(box.yaw)
    d = np.asarray(point, dtype=float) - np.asarray(box.center, dtype=float)
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return bool(np.all(np.abs(local) <= np.asarray(box.size) / 2))


__all__ = [
    "GUIDE_MIN_CELLS",
    "CombinedPositionWeights",
    "PlanningWorld",
    "WorldData",
    "WorldModel",
    "box_contains",
    "planning_grid",
]
