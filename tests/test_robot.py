"""The quadruped model: leg detection, IK, height band, collisions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from hyperguider.errors import RobotError
from hyperguider.robot import (
    CollisionWorld,
    Contact,
    list_robots,
    load_robot,
    package_share_dir,
    urdf_path,
)
from hyperguider.robot._model import COMFORT_BAND

NAMES = [n for n, _ in list_robots()]


@pytest.fixture(scope="module")
def go1():
    return load_robot("go1")


@pytest.fixture(scope="module")
def ws(go1):
    return go1.workspace()


def _pose(z: float, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def test_catalog_lists_the_nine_quadrupeds():
    assert NAMES == ["go1", "go2", "a1", "b1", "laikago", "solo12", "anymal_b", "anymal_c", "hyq"]
    assert all(desc for _, desc in list_robots())
    assert (package_share_dir() / "example-robot-data").is_dir()
    assert urdf_path("solo12").name == "solo12.urdf"
    with pytest.raises(RobotError, match="unknown robot 'spot'"):
        urdf_path("spot")


@pytest.mark.parametrize("name", NAMES)
def test_every_robot_loads_with_four_sensible_legs(name):
    robot = load_robot(name)
    assert [leg.name for leg in robot.legs] == ["FL", "FR", "RL", "RR"]
    hips = np.stack([leg.hip_in_trunk for leg in robot.legs])
    assert min(hips[0, 0], hips[1, 0]) > max(hips[2, 0], hips[3, 0])  # front ahead of rear
    assert hips[0, 1] > hips[1, 1] and hips[2, 1] > hips[3, 1]  # left of right
    assert len({i for leg in robot.legs for i in leg.q_index}) == 12
    # Standing: feet level below the trunk at the nominal height, within the band.
    h_min, h_max = robot.height_band()
    assert 0 < h_min < robot.standing_height < h_max
    feet = robot.nominal_feet_in_trunk
    assert np.allclose(feet[:, 2], -robot.standing_height + robot.sole_offset, atol=1e-5)
    # Our chain FK agrees with pinocchio's.
    rng = np.random.default_rng(1)
    joints = rng.uniform(robot.lower, robot.upper).clip(-2, 2)
    q = robot.configuration(_pose(0.0), joints)
    world = robot.workspace().forward(q)
    assert np.allclose(world, robot.feet_in_trunk(joints), atol=1e-9)


def test_load_is_cached_and_accepts_paths(go1):
    assert load_robot("go1") is go1
    assert load_robot(urdf_path("go1")) is go1
    assert load_robot(str(urdf_path("go1"))).name == "go1"


def test_non_quadrupeds_and_bad_files_raise_robot_error(tmp_path):
    robots = package_share_dir() / "example-robot-data" / "robots"
    with pytest.raises(RobotError, match="not a quadruped"):
        load_robot(robots / "ur_description" / "urdf" / "ur5_robot.urdf")
    with pytest.raises(RobotError, match="not a quadruped"):
        load_robot(robots / "panda_description" / "urdf" / "panda.urdf")
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot")
    with pytest.raises(RobotError, match="broken.urdf"):
        load_robot(bad)
    with pytest.raises(RobotError, match="nor a URDF file"):
        load_robot(tmp_path / "missing.urdf")
    with pytest.raises(RobotError, match="nor a URDF file"):
        load_robot("not-a-robot")


def test_ik_round_trip_respects_limits(go1, ws):
    rng = np.random.default_rng(0)
    solved = 0
    for _ in range(200):
        leg = int(rng.integers(4))
        g = go1.legs[leg]
        q_true = rng.uniform(g.lower, g.upper)
        joints = np.array(go1.nominal_joints)
        joints[3 * leg : 3 * leg + 3] = q_true
        target = go1.feet_in_trunk(joints)[leg]
        q, ok = ws.leg_ik(leg, target)
        assert ok, (leg, q_true)
        assert np.all(q >= g.lower - 1e-12) and np.all(q <= g.upper + 1e-12)
        joints[3 * leg : 3 * leg + 3] = q
        world = ws.forward(go1.configuration(np.eye(4), joints))[leg]
        assert np.linalg.norm(world - target) < 1e-4
        solved += 1
    assert solved == 200


def test_ik_unreachable_is_not_ok(go1, ws):
    far = go1.legs[0].hip_in_trunk + [0, 0, -1.0]
    q, ok = ws.leg_ik(0, far)
    assert not ok and q.shape == (3,)
    # Within the links' reach but straight inward at hip height: the hip roll limit blocks it.
    target = go1.legs[0].hip_in_trunk + [0.0, -0.35, 0.0]
    assert np.linalg.norm(target - go1.legs[0].hip_in_trunk) < go1.legs[0].reach
    q, ok = ws.leg_ik(0, target)
    assert not ok
    assert np.all(q >= go1.legs[0].lower) and np.all(q <= go1.legs[0].upper)


def test_full_ik_and_configuration_round_trip(go1, ws):
    T = _pose(go1.standing_height - 0.03, 1.0, 2.0)
    c, s = np.cos(0.4), np.sin(0.4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    feet = (go1.nominal_feet_in_trunk @ T[:3, :3].T) + T[:3, 3]
    feet[:, 2] = 0.0 + go1.sole_offset
    joints, ok = ws.full_ik(T, feet, go1.nominal_joints)
    assert ok.all()
    q = go1.configuration(T, joints)
    assert np.allclose(ws.forward(q), feet, atol=1e-5)
    T2, j2 = go1.split_configuration(q)
    assert np.allclose(T2, T) and np.allclose(j2, joints)
    feet[0, 2] += 1.0  # a foot a metre up is out of reach
    _, ok = ws.full_ik(T, feet)
    assert list(ok) == [False, True, True, True]


def test_batched_ik_answers_as_one_leg_at_a_time(go1, ws):
    """full_ik, stance_ik and chain_ik solve all legs or points in one kernel call each; they
    give leg_ik's joints bit for bit, and stop where its loop would, for the same reason."""
    rng = np.random.default_rng(7)
    nominal = np.asarray(go1.nominal_feet_in_trunk)
    seed0 = np.asarray(go1.nominal_joints, dtype=float)
    failures = {"stance": 0, "chain": 0}
    for trial in range(60):
        local = nominal + rng.normal(scale=0.04, size=(4, 3))
        if trial % 10 == 0:
            local[trial % 4, 2] -= 1.0  # out of reach
        seed = seed0 + rng.normal(scale=0.1, size=12)
        one = [ws.leg_ik(i, local[i], seed[3 * i : 3 * i + 3]) for i in range(4)]
        joints, ok = ws.full_ik(np.eye(4), local, seed)
        assert np.array_equal(joints, np.concatenate([q for q, _ in one]))
        assert list(ok) == [k for _, k in one]
        legs = rng.random(4) < 0.75
        step = 0.15
        expect, fail = seed.copy(), (-1, False)
        for i in np.flatnonzero(legs):
            q, k = ws.leg_ik(int(i), local[i], expect[3 * i : 3 * i + 3])
            if not k or np.abs(q - expect[3 * i : 3 * i + 3]).max() > step:
                fail = (int(i), not k)
                break
            expect[3 * i : 3 * i + 3] = q
        got, leg, ik = ws.stance_ik(local, legs, seed, step)
        assert (leg, ik) == fail and np.array_equal(got, expect)
        failures["stance"] += leg >= 0
    # A swing leg along a line of points, by continuation, one leg_ik call per point.
    for trial in range(20):
        start = nominal[1] + rng.normal(scale=0.02, size=3)
        stop = start + [0.0, 0.0, 0.06 if trial % 4 else 0.9]  # the last: out of reach
        pts = start + np.linspace(0.0, 1.0, 12)[:, None] * (stop - start)
        q, expect, fail = seed0[3:6].copy(), [], (-1, False)
        for j, p in enumerate(pts):
            q3, k = ws.leg_ik(1, p, q)
            if not k or np.abs(q3 - q).max() > 0.3:
                fail = (j, not k)
                break
            expect.append(q3)
            q = q3
        got, bad, ik = ws.chain_ik(1, pts, seed0[3:6], 0.3)
        assert (bad, ik) == fail
        n = len(expect)
        assert np.array_equal(got[:n], np.reshape(expect, (n, 3)))
        failures["chain"] += bad >= 0
    assert all(failures.values()), failures  # the failing cases were exercised too


def test_go1_height_band_and_standability(go1):
    h_min, h_max = go1.height_band()
    assert h_min < go1.standing_height < h_max < 0.45
    assert 0.05 < go1.max_step_height < h_max
    assert np.all(go1.trunk_half_extents > 0.02)
    # The planner's band: the comfortable part of the kinematic band around the stance ...
    lo, hi = go1.comfort_band()
    assert h_min <= lo < go1.standing_height < hi <= h_max
    assert hi - lo == pytest.approx(2 * COMFORT_BAND * go1.standing_height, rel=0.05)
    # ... measured from the top of the supporting voxel, half a voxel above the surface.
    st = go1.standability(0.05)
    assert st.h_min == pytest.approx(lo - 0.025)
    assert st.h_max == pytest.approx(hi - 0.025)
    assert st.clearance == pytest.approx(go1.trunk_top)
    # The envelope is as wide as the robot stands (go1's stance ~0.29 m), not the footprint
    # radius, and starts above what the feet step onto.
    assert st.body_radius == pytest.approx(go1.body_half_width)
    assert go1.trunk_half_extents[1] < go1.body_half_width < 0.17 < go1.footprint_radius
    assert st.rise == pytest.approx(go1.step_rise)
    assert 0.10 < go1.step_rise < go1.max_step_height
    with pytest.raises(RobotError, match="voxel_size"):
        go1.standability(0.0)


def test_standing_on_flat_ground_is_collision_free(go1, ws):
    ground = trimesh.creation.box(extents=(4, 4, 0.2))
    ground.apply_translation((0, 0, -0.1))  # top face at z = 0
    world = CollisionWorld(ground)
    q = go1.nominal_q  # trunk at standing height above z = 0
    assert ws.collide(world, q) == []
    assert not ws.collides(world, q)
    # The feet do touch the ground.
    feet = ws.collide(world, q, ignore_feet=False)
    assert {c.link for c in feet} == {leg_foot for leg_foot in _foot_links(go1)}
    # Sinking the trunk 10 cm pushes the legs into the ground.
    low = np.array(q)
    low[2] -= 0.10
    assert ws.collides(world, low)


def test_a_scene_cut_into_tiles_collides_like_one_bvh(go1, ws, monkeypatch):
    """Large scenes are one BVH per tile of triangles: every triangle is in exactly one
    tile, and the robot touches the same links, as deep, as with one BVH."""
    from hyperguider.robot import _collision_world

    ground = trimesh.creation.box(extents=(4, 4, 0.2))
    ground.apply_translation((0, 0, -0.1))
    ground = ground.subdivide().subdivide().subdivide()  # 768 triangles
    rng = np.random.default_rng(11)
    ground.vertices[:, 2] += rng.uniform(-0.03, 0.03, len(ground.vertices)) * (
        ground.vertices[:, 2] > -0.05
    )
    whole = CollisionWorld(ground)
    monkeypatch.setattr(_collision_world, "TILE_TRIANGLES", 50)
    split = _collision_world._split_large(np.asarray(ground.vertices), np.asarray(ground.faces))
    tiles = _collision_world._tiles(*split)
    assert len(tiles) >= 9
    corners = np.concatenate([v[f].reshape(-1, 9) for v, f in tiles])
    ref = split[0][split[1]].reshape(-1, 9)
    assert len(corners) == len(ref)
    assert np.array_equal(np.unique(corners, axis=0), np.unique(ref, axis=0))
    tiled = CollisionWorld(ground)
    assert len(tiled._snapshot()[1]) == len(tiles)
    for a, b in _contacts_sunk_into_both(go1, ws, whole, tiled):
        deep = max((c.depth for c in a), default=0.0)
        assert max((c.depth for c in b), default=0.0) == pytest.approx(deep, abs=1e-9)


def _contacts_sunk_into_both(go1, ws, world_a, world_b):
    """go1's contacts with `world_a` and `world_b`, standing and sunk 6, 12 and 20 cm, feet
    ignored or not: the pairs, after asserting that the same links touch in both worlds."""
    ws2 = go1.workspace()
    pairs = []
    for dz in (0.0, -0.06, -0.12, -0.2):
        q = np.array(go1.nominal_q)
        q[2] += dz
        for feet in (True, False):
            a = ws.collide(world_a, q, ignore_feet=feet)
            b = ws2.collide(world_b, q, ignore_feet=feet)
            assert {c.link for c in a} == {c.link for c in b}, (dz, feet)
            pairs.append((a, b))
    return pairs


def test_large_triangles_are_split_for_the_bvh(go1, ws, monkeypatch):
    """A scene's long triangles (a 4 m tread) are split until no edge is longer than
    SPLIT_EDGE_M, so the BVH's leaves are robot-sized and cull: the surface stays the same
    (area, bounds) and the robot touches the same links as without the split; a
    scene past SPLIT_BUDGET is split coarser to stay within it."""
    from hyperguider.robot import _collision_world

    ground = trimesh.creation.box(extents=(4, 4, 0.2))
    ground.apply_translation((0, 0, -0.1))
    v, f = _collision_world._split_large(np.asarray(ground.vertices), np.asarray(ground.faces))
    assert len(f) > 100 * len(ground.faces)
    tri = v[f]
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    assert edges.max() <= _collision_world.SPLIT_EDGE_M + 1e-9
    split = trimesh.Trimesh(v, f, process=False)
    assert split.area == pytest.approx(ground.area)
    assert np.allclose(split.bounds, ground.bounds)
    world = CollisionWorld(ground)
    assert world._snapshot()[1][0][1].num_tris == len(f)
    monkeypatch.setattr(_collision_world, "SPLIT_EDGE_M", 100.0)
    whole = CollisionWorld(ground)
    assert whole._snapshot()[1][0][1].num_tris == len(ground.faces)
    # The same links; not the same depths: a deep shape escapes a small triangle sideways
    # sooner than a large one, and nothing but reports reads a depth.
    assert _contacts_sunk_into_both(go1, ws, whole, world)
    monkeypatch.setattr(_collision_world, "SPLIT_EDGE_M", 0.25)
    monkeypatch.setattr(_collision_world, "SPLIT_BUDGET", 1000)
    v, f = _collision_world._split_large(np.asarray(ground.vertices), np.asarray(ground.faces))
    assert len(ground.faces) < len(f) <= 1000


def _foot_links(robot):
    return {robot.model.frames[leg.foot_frame].name for leg in robot.legs}


def test_trunk_inside_obstacle_box_reports_contacts(go1, ws):
    world = CollisionWorld()
    q = np.array(go1.nominal_q)
    assert ws.collide(world, q) == []
    world.add_box("crate", center=[0.0, 0.0, go1.standing_height + 0.10], size=[0.6, 0.6, 0.2])
    contacts = ws.collide(world, q)
    assert contacts and all(isinstance(c, Contact) for c in contacts)
    trunk = [c for c in contacts if c.obstacle == "crate" and c.link in ("base", "trunk")]
    assert trunk
    for c in contacts:
        assert np.linalg.norm(c.normal) == pytest.approx(1.0)
        assert c.depth >= 0
    # The box sits above the trunk centre: it pushes the trunk down.
    assert all(c.normal[2] < -0.9 for c in trunk)
    # Move the box away, back, then remove it.
    world.update_box("crate", center=[3.0, 0.0, 0.5], size=[0.6, 0.6, 0.2])
    assert ws.collide(world, q) == []
    world.update_box("crate", center=[0.0, 0.0, go1.standing_height], size=[0.2, 0.2, 0.2], yaw=0.3)
    assert ws.collides(world, q)
    world.remove_box("crate")
    assert world.box_ids() == [] and not ws.collides(world, q)
    with pytest.raises(RobotError, match="no obstacle box 'crate'"):
        world.remove_box("crate")
    with pytest.raises(RobotError, match="sizes must be positive"):
        world.add_box("flat", [0, 0, 0], [1, 1, 0])


def test_workspaces_are_independent(go1):
    a, b = go1.workspace(), go1.workspace()
    assert a.data is not b.data
    qa = np.array(go1.nominal_q)
    qb = go1.configuration(_pose(1.0, 5.0), go1.nominal_joints)
    fa, fb = a.forward(qa), b.forward(qb)
    assert np.allclose(a.forward(qa), fa) and not np.allclose(fa, fb)


def test_mesh_collision_shapes_become_convex(go1):
    solo = load_robot("solo12")
    import coal

    kinds = {type(g.geometry).__name__ for g in solo.geometry.geometryObjects}
    assert kinds <= {"Convex", "Box"}
    assert isinstance(go1.geometry.geometryObjects[0].geometry, coal.Box)
    assert pin.GeometryModel  # pinocchio geometry model is the container
