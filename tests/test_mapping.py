"""Voxelization, virtual obstacles and standable cells (hyperguider.mapping)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from hyperguider.errors import MapError, PlanningError, SceneError
from hyperguider.mapping import (
    NO_TERRAIN,
    BoxObstacle,
    GridSpec,
    Standability,
    VoxelGrid,
    VoxelMap,
    standable_cells,
    support_terrain,
    voxelize,
    voxelize_into,
    voxelize_meshes,
)

H = 0.1
SPEC = GridSpec((0.0, 0.0, 0.0), H, (16, 16, 16))


def _clip(poly: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of a planar convex polygon (n, 3) inside box [lo, hi]."""
    for axis in range(3):
        for bound, sign in ((lo[axis], 1.0), (hi[axis], -1.0)):
            if len(poly) == 0:
                return poly
            d = sign * (poly[:, axis] - bound)
            out = []
            for i in range(len(poly)):
                p, q, dp, dq = poly[i], poly[(i + 1) % len(poly)], d[i], d[(i + 1) % len(poly)]
                if dp >= 0:
                    out.append(p)
                if (dp >= 0) != (dq >= 0):
                    out.append(p + (q - p) * (dp / (dp - dq)))
            poly = np.array(out).reshape(-1, 3)
    return poly


def _single(tri: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.asarray(tri, float), [[0, 1, 2]], process=False)


def _random_triangles(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    tris = []
    for t in range(n):
        centre = rng.uniform(0.4, 1.2, 3)
        tri = centre + rng.normal(0, 0.15, (3, 3))
        if t % 3 == 0:
            tri = np.round(tri / (H / 2)) * (H / 2)  # vertices on voxel faces and edges
        if t % 7 == 0:
            tri[:, 2] = tri[0, 2]  # flat, like a floor
        tris.append(tri)
    return tris


def test_voxelize_is_exactly_the_voxels_a_triangle_meets() -> None:
    # Oracle: clip the triangle against each voxel box (independent of the SAT kernel).
    rng = np.random.default_rng(1)
    tol = 1e-4 * H
    for tri in _random_triangles(rng, 40):
        occ = voxelize(_single(tri), H, spec=SPEC).occupied
        lo = np.maximum(np.floor(tri.min(axis=0) / H).astype(int) - 1, 0)
        hi = np.minimum(np.floor(tri.max(axis=0) / H).astype(int) + 2, 16)
        inside_box = np.zeros_like(occ)
        inside_box[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True
        assert not np.any(occ & ~inside_box)
        for idx in np.argwhere(inside_box):
            box_lo, box_hi = idx * H, (idx + 1) * H
            grown = len(_clip(tri, box_lo - tol, box_hi + tol)) > 0
            shrunk = len(_clip(tri, box_lo + tol, box_hi - tol)) > 0
            if occ[tuple(idx)]:
                assert grown, f"voxel {idx} occupied but the triangle misses it: {tri}"
            if shrunk:
                assert occ[tuple(idx)], f"voxel {idx} meets the triangle but is empty: {tri}"


def test_voxelize_covers_sampled_points_and_nothing_far() -> None:
    rng = np.random.default_rng(2)
    for tri in _random_triangles(rng, 60):
        occ = voxelize(_single(tri), H, spec=SPEC).occupied
        bary = rng.dirichlet((1, 1, 1), 2000)
        pts = np.concatenate([bary @ tri, tri, (tri + np.roll(tri, 1, axis=0)) / 2])
        idx = SPEC.world_to_index(pts)
        idx = idx[SPEC.contains(idx)]
        assert occ[tuple(idx.T)].all()
        centres = SPEC.index_to_world(np.argwhere(occ))
        closest = trimesh.triangles.closest_point(np.repeat(tri[None], len(centres), 0), centres)
        dist = np.linalg.norm(closest - centres, axis=1)
        assert np.all(dist <= math.sqrt(3) / 2 * H + 1e-9)


def test_box_mesh_gives_its_voxel_shell_and_filled_block() -> None:
    box = trimesh.creation.box(bounds=[(0.12, 0.23, 0.31), (0.43, 0.58, 0.49)])
    expected = np.zeros(SPEC.shape, bool)
    expected[1:5, 2:6, 3:5] = True  # floor(0.12/0.1)=1 .. floor(0.43/0.1)=4, etc.
    filled = voxelize(box, H, spec=SPEC, fill=True).occupied
    np.testing.assert_array_equal(filled, expected)
    shell = voxelize(box, H, spec=SPEC).occupied
    np.testing.assert_array_equal(shell, expected)  # 2 voxels thick in z: no interior
    big = trimesh.creation.box(bounds=[(0.12, 0.23, 0.31), (0.93, 0.98, 0.99)])
    shell = voxelize(big, H, spec=SPEC).occupied
    interior = np.zeros(SPEC.shape, bool)
    interior[2:9, 3:9, 4:9] = True
    assert not shell[interior].any()
    assert shell.sum() == 9 * 8 * 7 - interior.sum()


def test_face_on_a_voxel_boundary_touches_both_sides() -> None:
    floor = trimesh.creation.box(bounds=[(0.05, 0.05, 0.2), (0.95, 0.95, 0.3)])
    occ = voxelize(floor, H, spec=SPEC).occupied
    # Faces at z = 0.2 and 0.3 lie on voxel faces: the closed boxes below and above touch them.
    assert set(np.unique(np.argwhere(occ)[:, 2])) == {1, 2, 3}


def test_default_grid_covers_the_mesh() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    grid = voxelize(sphere, 0.05)
    assert np.all(grid.spec.origin_array <= sphere.bounds[0] - 0.05 + 1e-9)
    assert np.all(grid.spec.upper >= sphere.bounds[1] + 0.05 - 1e-9)
    assert np.allclose(
        np.asarray(grid.spec.origin) / 0.05, np.round(np.asarray(grid.spec.origin) / 0.05)
    )
    idx = grid.spec.world_to_index(sphere.vertices)
    assert grid.occupied[tuple(idx.T)].all()


def test_fill_closed_sphere() -> None:
    spec = GridSpec((-0.6, -0.6, -0.6), 0.05, (24, 24, 24))
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.45)
    centres = spec.index_to_world(np.indices(spec.shape).reshape(3, -1).T).reshape(24, 24, 24, 3)
    r = np.linalg.norm(centres, axis=-1)
    shell = voxelize(sphere, 0.05, spec=spec).occupied
    filled = voxelize(sphere, 0.05, spec=spec, fill=True).occupied
    assert not shell[r < 0.3].any()
    assert filled[r < 0.45 - 0.05].all()
    assert not filled[r > 0.45 + 0.05].any()
    assert np.all(filled >= shell)


def test_scene_terrain_ids_later_meshes_win_and_outside_is_ignored() -> None:
    a = trimesh.creation.box(bounds=[(0.05, 0.05, 0.05), (0.55, 0.55, 0.15)])
    b = trimesh.creation.box(bounds=[(0.45, 0.05, 0.05), (0.95, 0.55, 0.15)])
    grid = voxelize_meshes([a, b], H, terrains=[3, 7], spec=SPEC)
    occ_a = voxelize(a, H, spec=SPEC).occupied
    occ_b = voxelize(b, H, spec=SPEC).occupied
    np.testing.assert_array_equal(grid.occupied, occ_a | occ_b)
    assert np.all(grid.terrain[occ_b] == 7)
    assert np.all(grid.terrain[occ_a & ~occ_b] == 3)
    assert np.all(grid.terrain[~grid.occupied] == NO_TERRAIN)
    far = trimesh.creation.box(bounds=[(5, 5, 5), (6, 6, 6)])
    occ = np.zeros(SPEC.shape, bool)
    assert voxelize_into(occ, SPEC, far) is None and not occ.any()
    region = voxelize_into(occ, SPEC, a)
    assert occ[region].sum() == occ.sum() > 0  # the returned region holds all of the mesh


def test_voxelize_rejects_bad_input() -> None:
    with pytest.raises(SceneError, match="voxel_size"):
        voxelize(trimesh.creation.box(), 0.0)
    with pytest.raises(SceneError, match="non-finite"):
        voxelize(_single([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]]), 0.1)
    with pytest.raises(SceneError, match="Trimesh"):
        voxelize("box.stl", 0.1)  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="3 meshes but 2 terrain"):
        voxelize_meshes([trimesh.creation.box()] * 3, 0.1, terrains=[0, 1])


# --- virtual obstacles -------------------------------------------------------------------


def _scene_map() -> VoxelMap:
    occ = np.zeros(SPEC.shape, bool)
    occ[:, :, 0] = True
    occ[4:7, 4:7, :5] = True
    return VoxelMap(VoxelGrid(SPEC, occ))


def test_obstacle_add_remove_restores_occupancy() -> None:
    vmap = _scene_map()
    before = vmap.occupied.copy()
    oid = vmap.add_obstacle(BoxObstacle((0.5, 0.5, 0.3), (0.4, 0.2, 0.2)))
    expected = before.copy()
    expected[3:7, 4:6, 2:4] = True  # x 0.3..0.7, y 0.4..0.6, z 0.2..0.4
    np.testing.assert_array_equal(vmap.occupied, expected)
    assert vmap.last_region == (slice(3, 7), slice(4, 6), slice(2, 4))
    assert vmap.obstacles == {oid: BoxObstacle((0.5, 0.5, 0.3), (0.4, 0.2, 0.2))}
    assert vmap.remove_obstacle(oid) == (slice(3, 7), slice(4, 6), slice(2, 4))
    np.testing.assert_array_equal(vmap.occupied, before)
    assert vmap.obstacles == {}


def test_overlapping_obstacles_and_update() -> None:
    vmap = _scene_map()
    before = vmap.occupied.copy()
    a = vmap.add_obstacle(BoxObstacle((1.0, 1.0, 0.5), (0.4, 0.4, 0.4)))
    b = vmap.add_obstacle(BoxObstacle((1.1, 1.1, 0.5), (0.4, 0.4, 0.4)))
    only_b = BoxObstacle((1.1, 1.1, 0.5), (0.4, 0.4, 0.4))
    vmap.remove_obstacle(a)
    solo = _scene_map()
    solo.add_obstacle(only_b)
    np.testing.assert_array_equal(vmap.occupied, solo.occupied)  # the overlap stays for b
    region = vmap.update_obstacle(b, BoxObstacle((0.5, 1.2, 0.5), (0.2, 0.2, 0.2)))
    assert region == (slice(4, 13), slice(9, 13), slice(3, 7))  # old and new places
    moved = _scene_map()
    moved.add_obstacle(BoxObstacle((0.5, 1.2, 0.5), (0.2, 0.2, 0.2)))
    np.testing.assert_array_equal(vmap.occupied, moved.occupied)
    vmap.add_obstacle(BoxObstacle((0.5, 0.5, 0.2), (0.4, 0.4, 0.4)))  # overlaps the scene
    vmap.clear_obstacles()
    np.testing.assert_array_equal(vmap.occupied, before)
    assert not vmap.obstacle_mask.any()


def test_turned_obstacle_occupies_the_voxels_it_overlaps() -> None:
    vmap = VoxelMap(VoxelGrid(SPEC, np.zeros(SPEC.shape, bool)))
    box = BoxObstacle((0.8, 0.8, 0.8), (0.6, 0.25, 0.3), yaw=0.6)
    vmap.add_obstacle(box)
    occ = vmap.occupied
    assert np.array_equal(np.unique(np.argwhere(occ)[:, 2]), [6, 7, 8, 9])
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    layer = occ[:, :, 7]
    for i in range(16):
        for j in range(16):
            # Rectangle ∩ voxel square via clipping in the box frame (z is a dummy 0).
            square = np.array([[i, j], [i + 1, j], [i + 1, j + 1], [i, j + 1]]) * H - 0.8
            local = np.column_stack([square @ [c, s], square @ [-s, c], np.zeros(4)])
            half = np.array([0.3, 0.125, 1.0])
            overlap = _clip(local, -half - 1e-6, half + 1e-6)
            strict = _clip(local, -half + 1e-6, half - 1e-6)
            if layer[i, j]:
                assert len(overlap) >= 3, (i, j)
            if len(strict) >= 3:
                assert layer[i, j], (i, j)


def test_obstacle_outside_grid_is_kept_but_changes_nothing() -> None:
    vmap = _scene_map()
    before = vmap.occupied.copy()
    oid = vmap.add_obstacle(BoxObstacle((10.0, 10.0, 10.0), (1.0, 1.0, 1.0)))
    assert vmap.last_region is None and oid in vmap.obstacles
    np.testing.assert_array_equal(vmap.occupied, before)
    assert vmap.update_obstacle(oid, BoxObstacle((1.55, 0.5, 0.5), (0.5, 0.2, 0.2))) == (
        slice(13, 16),
        slice(4, 6),
        slice(4, 6),
    )  # clipped at the grid's edge
    assert vmap.remove_obstacle(oid) is not None
    np.testing.assert_array_equal(vmap.occupied, before)


def test_bad_obstacles_raise_session_error() -> None:
    with pytest.raises(MapError, match="positive"):
        BoxObstacle((0, 0, 0), (1, 0, 1))
    with pytest.raises(MapError, match="non-finite"):
        BoxObstacle((0, math.inf, 0), (1, 1, 1))
    with pytest.raises(MapError, match="3 values"):
        BoxObstacle((0, 0), (1, 1, 1))  # type: ignore[arg-type]
    with pytest.raises(MapError, match="numbers"):
        BoxObstacle(("a", 0, 0), (1, 1, 1))  # type: ignore[arg-type]
    vmap = _scene_map()
    with pytest.raises(MapError, match="no obstacle with id 9"):
        vmap.remove_obstacle(9)
    with pytest.raises(MapError, match="BoxObstacle"):
        vmap.add_obstacle((0, 0, 0))  # type: ignore[arg-type]
    assert not vmap.occupied.flags.writeable


# --- standable cells ------------------------------------------------------------------------


def test_flat_floor_band_layers() -> None:
    spec = GridSpec((0, 0, 0), 0.05, (8, 8, 20))
    occ = np.zeros(spec.shape, bool)
    occ[:, :, 2] = True  # floor top face at z = 0.15
    st = standable_cells(occ, spec, Standability(0.2, 0.3, 0.1, 0.0))
    # Centre of layer k is 0.05 (k + 0.5) - 0.15 above the floor: 0.2..0.3 for k = 7, 8.
    expected = np.zeros(spec.shape, bool)
    expected[:, :, 7:9] = True
    np.testing.assert_array_equal(st, expected)
    occ[:, :, 10] = True  # a ceiling from 0.5: layer 8 needs 0.425..0.525 free, 7 fits
    st = standable_cells(occ, spec, Standability(0.2, 0.3, 0.1, 0.0))
    expected[:, :, 8] = False
    expected[:, :, 15:17] = True  # and the robot could stand on top of it
    np.testing.assert_array_equal(st, expected)


def test_two_layers_under_and_on_an_overhang() -> None:
    spec = GridSpec((0, 0, 0), 0.05, (12, 6, 20))
    occ = np.zeros(spec.shape, bool)
    occ[:, :, 0] = True
    occ[:6, :, 10] = True  # a table over the left half
    st = standable_cells(occ, spec, Standability(0.1, 0.2, 0.1, 0.0))
    layers = {tuple(np.flatnonzero(st[i, 3])) for i in range(12)}
    assert [tuple(np.flatnonzero(st[i, 3])) for i in (0, 5, 6, 11)] == [
        (3, 4, 13, 14),
        (3, 4, 13, 14),
        (3, 4),
        (3, 4),
    ]
    assert layers == {(3, 4, 13, 14), (3, 4)}


def test_body_radius_keeps_cells_away_from_walls_and_is_a_disk() -> None:
    spec = GridSpec((0, 0, 0), 0.05, (21, 21, 8))
    occ = np.zeros(spec.shape, bool)
    occ[:, :, 0] = True
    occ[10, 10, 1:] = True  # a thin pole
    r = 0.1
    st = standable_cells(occ, spec, Standability(0.05, 0.1, 0.0, r))
    layer = st[:, :, 2]
    d = np.arange(21) - 10
    gap = np.maximum(np.abs(d) - 0.5, 0) * 0.05
    blocked = gap[:, None] ** 2 + gap[None, :] ** 2 < r * r
    np.testing.assert_array_equal(layer, ~blocked)
    assert not layer[8, 10] and not layer[10, 12] and layer[7, 10] and not layer[9, 9]
    assert layer[8, 8]  # the disk, not a square: the corner cell is far enough


def test_incremental_standable_equals_full_recompute() -> None:
    rng = np.random.default_rng(5)
    spec = GridSpec((0, 0, 0), 0.05, (40, 36, 30))
    occ = np.zeros(spec.shape, bool)
    occ[:, :, 0] = True
    occ[10:20, 5:15, 8] = True
    occ[25:30, 20:33, :12] = True
    vmap = VoxelMap(VoxelGrid(spec, occ))
    params = Standability(0.12, 0.3, 0.15, 0.11)
    st = standable_cells(vmap.occupied, spec, params)
    ids: list[int] = []
    for step in range(40):
        box = BoxObstacle(
            tuple(rng.uniform((0, 0, 0), (2.0, 1.8, 1.5))),
            tuple(rng.uniform(0.05, 0.6, 3)),
            rng.uniform(-3, 3),
        )
        op = rng.integers(3) if ids else 0
        if op == 0:
            ids.append(vmap.add_obstacle(box))
        elif op == 1:
            vmap.update_obstacle(ids[rng.integers(len(ids))], box)
        else:
            vmap.remove_obstacle(ids.pop(rng.integers(len(ids))))
        if vmap.last_region is not None:
            standable_cells(vmap.occupied, spec, params, region=vmap.last_region, out=st)
        full = standable_cells(vmap.occupied, spec, params)
        assert np.array_equal(st, full), f"step {step}"
    assert st.any()


def test_support_terrain_names_the_supporting_voxel() -> None:
    spec = GridSpec((0, 0, 0), 0.05, (10, 4, 20))
    occ = np.zeros(spec.shape, bool)
    terrain = np.full(spec.shape, NO_TERRAIN, np.uint8)
    occ[:, :, 0] = True
    terrain[:5, :, 0] = 1
    terrain[5:, :, 0] = 2
    occ[:3, :, 8] = True
    terrain[:3, :, 8] = 4
    params = Standability(0.1, 0.2, 0.1, 0.0)
    st = standable_cells(occ, spec, params)
    sup = support_terrain(occ, terrain, spec, params, st)
    assert sup.dtype == np.uint8
    assert list(sup[0, 0, [3, 11]]) == [1, 4] and sup[7, 0, 3] == 2
    assert np.all(sup[~st] == NO_TERRAIN) and np.all(sup[st] != NO_TERRAIN)
    np.testing.assert_array_equal(support_terrain(occ, terrain, spec, params), sup)


def test_standability_validation() -> None:
    with pytest.raises(PlanningError, match="h_min <= h_max"):
        Standability(0.3, 0.2, 0.1, 0.1)
    with pytest.raises(PlanningError, match="finite"):
        Standability(0.1, math.nan, 0.1, 0.1)
    with pytest.raises(PlanningError, match=">= 0"):
        Standability(0.1, 0.2, -0.1, 0.1)
    occ = np.zeros((3, 3, 3), bool)
    with pytest.raises(PlanningError, match="shape"):
        standable_cells(occ, SPEC, Standability(0.1, 0.2, 0.1, 0.1))
    with pytest.raises(PlanningError, match="needs out"):
        standable_cells(
            np.zeros(SPEC.shape, bool),
            SPEC,
            Standability(0.1, 0.2, 0.1, 0.1),
            region=(slice(0, 2),) * 3,
        )


def test_benchmark_scene_and_superset_of_trimesh() -> None:
    # Keeps benchmarks/bench_voxelize.py working, and checks ours ⊇ trimesh's voxels.
    path = Path(__file__).parents[1] / "benchmarks" / "bench_voxelize.py"
    spec_ = importlib.util.spec_from_file_location("bench_voxelize", path)
    bench = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(bench)
    parts = bench.build_apartment()
    scene = trimesh.util.concatenate(parts)
    assert 35_000 <= len(scene.faces) <= 45_000
    assert np.allclose(scene.bounds[1] - scene.bounds[0], (9.0, 9.0, 2.4))
    room = trimesh.util.concatenate([p for p in parts if np.all(p.bounds[1][:2] <= 3.1)])
    result = bench.compare_with_trimesh(room, 0.1)
    assert result["trimesh_not_in_ours"] == 0
    assert 0 < result["trimesh_voxels"] <= result["ours_voxels"]
