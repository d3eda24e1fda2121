"""Issue 13, scale: the generated building, the column kernels and the coarse A* guide.

Cheap on purpose (seconds): the 10 m building, and small synthetic grids. The 50 m numbers
live in benchmarks/bench_scale.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from hyperguider import load_robot
from hyperguider.errors import MapError, NoPathError
from hyperguider.mapping import (
    BoxObstacle,
    GridSpec,
    Standability,
    VoxelGrid,
    VoxelMap,
    standable_cells,
    support_terrain,
    voxelize_meshes,
)
from hyperguider.mapping import standable as standable_mod
from hyperguider.planning.grid_astar import grid_astar
from hyperguider.planning.guide import CoarseGuide, coarse_distances, coarse_map
from hyperguider.planning.world import PlanningWorld
from hyperguider.scene import load_scene
from hyperguider.scene.building import STOREY, building_layout, write_building


@pytest.fixture(scope="module")
def building(tmp_path_factory):
    """The 10 m building, written to PLY files and imported through its scene file."""
    path = write_building(tmp_path_factory.mktemp("building"), 10.0)
    return load_scene(path)


@pytest.fixture(scope="module")
def world(building):
    return PlanningWorld(building, load_robot("go1"))


def test_building_imports_with_two_floors_stairs_and_clutter(building):
    lo, hi = building.bounds()
    assert np.allclose(lo, [0.0, 0.0, -0.2]) and np.allclose(hi[:2], [10.0, 10.0])
    assert 5.5 < hi[2] <= 6.0
    names = {m.name for m in building.meshes}
    assert {"slabs", "walls", "stairs", "furniture-ground", "furniture-upper"} <= names
    # Furniture, not boxes alone: the triangle count grows with the floor area.
    assert sum(len(m.mesh.faces) for m in building.meshes) > 20_000


def test_stairs_connect_the_floors_and_a_plan_climbs_them(building, world):
    lay = building_layout(10.0)
    start = world.snap(world.seat(building.start), "start")
    goal = world.snap(world.seat(building.goal), "goal")
    plan = world.plan_global(world.seat(building.start), world.seat(building.goal))
    z = world.spec.index_to_world(plan.cells)[:, 2]
    assert tuple(plan.cells[0]) == start and tuple(plan.cells[-1]) == goal
    assert z[0] < 0.5 and z[-1] > STOREY  # from the ground floor to the upper one
    # The climb happens on the staircase: every cell halfway up lies over its footprint.
    xy = world.spec.index_to_world(plan.cells)[:, :2]
    mid = (z > 1.0) & (z < 2.0)
    assert mid.any()
    assert np.all((xy[mid, 0] > lay.stairs_x[0]) & (xy[mid, 0] < lay.stairs_x[1]))
    assert np.all(np.abs(xy[mid, 1] - lay.stairs_y) < 0.6)


def test_standable_kernel_equals_the_numpy_rules(world):
    occ = np.asarray(world.voxels.base)
    params = [
        world.standability,
        Standability(0.1, 0.3, 0.0, 0.2, None),
        Standability(0.0, 0.5, 0.3, 0.0, 0.1),
        Standability(0.15, 0.35, 0.1, 0.02, 0.05),
    ]
    for p in params:
        fast = standable_mod._block(occ, world.spec, p)
        ref = standable_mod._block_numpy(occ, world.spec, p)
        assert np.array_equal(fast, ref), p
    rng = np.random.default_rng(3)
    spec = GridSpec((0.0, 0.0, 0.0), 0.05, (23, 19, 70))  # nz > 64: two words a column
    occ = rng.random(spec.shape) < 0.08
    for p in params:
        assert np.array_equal(
            standable_mod._block(occ, spec, p), standable_mod._block_numpy(occ, spec, p)
        ), p


def test_support_terrain_kernel_names_the_voxel_below():
    rng = np.random.default_rng(4)
    spec = GridSpec((0.0, 0.0, 0.0), 0.05, (12, 9, 40))
    occ = rng.random(spec.shape) < 0.1
    ids = rng.integers(0, 6, spec.shape).astype(np.uint8)
    params = Standability(0.05, 0.3, 0.05, 0.0, None)
    standable = standable_cells(occ, spec, params)
    got = support_terrain(occ, ids, spec, params, standable)
    for i, j, k in np.argwhere(standable):
        below = np.flatnonzero(occ[i, j, : k + 1])[-1]
        assert got[i, j, k] == ids[i, j, below]
    assert np.all(got[~standable] == 255)


def test_direct_voxelization_keeps_later_meshes_terrain():
    spec = GridSpec((0.0, 0.0, 0.0), 0.1, (20, 20, 10))
    a = trimesh.creation.box(extents=(1.0, 1.0, 0.2))
    a.apply_translation((0.5, 0.5, 0.1))
    b = a.copy()
    b.apply_translation((0.5, 0.0, 0.0))
    grid = voxelize_meshes([a, b, a], 0.1, terrains=[1, 2, 3], spec=spec)
    only_b = voxelize_meshes([b], 0.1, spec=spec).occupied
    only_a = voxelize_meshes([a], 0.1, spec=spec).occupied
    assert np.array_equal(grid.occupied, only_a | only_b)
    assert np.all(grid.terrain[only_a] == 3)  # the last mesh wins where it reaches
    assert np.all(grid.terrain[only_b & ~only_a] == 2)
    assert np.all(grid.terrain[~grid.occupied] == 255)


def test_maps_split_over_threads_equal_one_thread(monkeypatch, building):
    """Voxelization (triangles split over threads) and the standable pass (rows split) give
    the same voxels, terrain and cells as one thread, on the 10 m building's meshes and with
    three threads even where one would do."""
    from hyperguider.mapping import threads

    meshes = [m.mesh for m in building.meshes]
    names = building.terrain_names()
    terrains = [names.index(m.terrain) for m in building.meshes]
    spec = GridSpec.covering(*building.bounds(), building.voxel_size)
    params = Standability(0.15, 0.35, 0.1, 0.2, 0.05)
    runs = []
    for split in (1, 3):
        monkeypatch.setattr(threads, "workers", lambda work, n=split: n)
        grid = voxelize_meshes(meshes, spec.voxel_size, terrains=terrains, spec=spec)
        runs.append((grid, standable_cells(grid.occupied, spec, params)))
    (one, st_one), (three, st_three) = runs
    assert one.occupied.any() and st_one.any()
    assert np.array_equal(one.occupied, three.occupied)
    assert np.array_equal(one.terrain, three.terrain)
    assert np.array_equal(st_one, st_three)


def test_obstacle_count_is_one_byte_and_overflow_is_refused():
    spec = GridSpec((0.0, 0.0, 0.0), 0.1, (6, 6, 6))
    vmap = VoxelMap(VoxelGrid(spec, np.zeros(spec.shape, dtype=bool)))
    box = BoxObstacle((0.3, 0.3, 0.3), (0.2, 0.2, 0.2))
    ids = [vmap.add_obstacle(box) for _ in range(255)]
    with pytest.raises(MapError, match="255"):
        vmap.add_obstacle(box)
    assert len(vmap.obstacles) == 255
    for oid in ids:
        vmap.remove_obstacle(oid)
    assert not vmap.occupied.any()


def _two_rooms() -> np.ndarray:
    """Two floors of a 40 x 40 grid joined by one ramp; a wall with a door on each floor."""
    grid = np.zeros((40, 40, 12), dtype=bool)
    grid[:, :, 1] = True
    grid[:, :, 9] = True
    grid[20, :, :] = False
    grid[20, 30:34, 1] = True  # the ground-floor door
    grid[20, 2:6, 9] = True  # the upper door
    for t in range(8):  # a ramp at the far y edge from floor 1 to floor 2
        grid[4 + t, 38:40, 1 + t] = True
    return grid


def test_coarse_distances_match_the_search_and_reach_everything_connected():
    grid = _two_rooms()
    coarse = coarse_map(grid, 4)
    dist, nxt = coarse_distances(coarse, (2, 2, 9), 4)
    assert dist[0, 0, 2] == 0 and nxt[0, 0, 2] == -1
    assert np.all(np.isfinite(dist[coarse]))  # the map is one component
    assert np.all(np.isinf(dist[~coarse]))
    for cell in [(9, 9, 0), (4, 8, 1), (9, 0, 2)]:
        if coarse[cell]:
            exact = grid_astar(coarse, (0, 0, 2), cell).cost
            assert dist[cell] == pytest.approx(exact)


def test_guided_search_finds_a_path_nearly_as_short_with_fewer_expansions():
    grid = _two_rooms()
    guide = CoarseGuide(grid)
    start, goal = (35, 2, 1), (35, 2, 9)
    exact = grid_astar(grid, start, goal)
    guided = grid_astar(grid, start, goal, guide=guide.for_goal(goal))
    assert tuple(guided.cells[-1]) == goal
    steps = np.abs(np.diff(guided.cells, axis=0)).max(axis=1)
    assert np.all(steps == 1) and np.all(grid[tuple(guided.cells.T)])
    assert guided.cost <= exact.cost * 1.05
    assert guided.expansions < exact.expansions
    # An edit that closes the ground-floor door: the guide must follow it.
    grid[20, 30:34, 1] = False
    guide.invalidate((slice(20, 21), slice(30, 34), slice(1, 2)))
    with pytest.raises(NoPathError):
        grid_astar(grid, start, goal, guide=guide.for_goal(goal))


def test_guided_search_goes_along_the_way_instead_of_widening_a_band():
    # A 12 x 8 m floor at 5 cm, three cells deep (the band of trunk heights over a floor),
    # with a wall whose gap is at the far end: the guided search must expand few more cells
    # than the path has (with a Euclidean, unweighted guide it expanded ~20x the path).
    grid = np.zeros((240, 160, 8), bool)
    grid[:, :, 2:5] = True
    grid[100:104, 0:140, :] = False
    guide = CoarseGuide(grid)
    for start, goal in [((3, 5, 3), (230, 120, 3)), ((3, 150, 3), (230, 5, 3))]:
        exact = grid_astar(grid, start, goal)
        guided = grid_astar(grid, start, goal, guide=guide.for_goal(goal))
        assert tuple(guided.cells[-1]) == goal
        assert guided.expansions <= 3 * len(guided.cells)
        assert guided.cost <= exact.cost * 1.01


def test_terrain_prior_arrays_equal_the_map_built_key_by_key():
    from hyperguider.mapping import PositionWeights, terrain_prior_arrays

    rng = np.random.default_rng(5)
    standable = rng.random((9, 8, 7)) < 0.4
    ids = rng.integers(0, 4, standable.shape).astype(np.uint8)
    ids[rng.random(standable.shape) < 0.2] = 255
    costs = np.array([0.0, 0.5, 0.0, 2.0])
    ref = PositionWeights()
    for cell in np.argwhere(standable):
        t = ids[tuple(cell)]
        if t != 255 and costs[t] > 0:
            ref.add(tuple(cell), costs[t])
    keys, values = terrain_prior_arrays(standable, ids, costs)
    rk, rv = ref.to_arrays()
    assert np.array_equal(keys, rk) and np.array_equal(values, rv)


def test_support_prior_equals_the_dense_support_terrain_path():
    from hyperguider.mapping import support_prior, terrain_prior_arrays

    rng = np.random.default_rng(6)
    spec = GridSpec((0.0, 0.0, 0.0), 0.05, (10, 11, 30))
    occ = rng.random(spec.shape) < 0.1
    ids = rng.integers(0, 4, spec.shape).astype(np.uint8)
    params = Standability(0.05, 0.3, 0.05, 0.0, None)
    standable = standable_cells(occ, spec, params)
    costs = np.array([0.0, 0.5, 0.0, 2.0])
    want = terrain_prior_arrays(
        standable, support_terrain(occ, ids, spec, params, standable), costs
    )
    got = support_prior(occ, ids, standable, costs)
    assert len(want[0]) > 0
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
