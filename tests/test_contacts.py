"""What a robot may touch (issue 20): feet only the ground they stand on, shanks nothing, and
no leg another leg or the trunk (less the pairs the robot's SRDF disables)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from hyperguider.planning.local_types import RobotState
from hyperguider.planning.validity import StateValidityChecker
from hyperguider.robot import CollisionWorld, list_robots, load_robot
from hyperguider.robot.self_collision import srdf_file
from hyperguider.robot.sole import MAX_STANCE_SOLE_DEPTH, MAX_STANDING_TILT_DEG

NAMES = [n for n, _ in list_robots()]


def _ground() -> trimesh.Trimesh:
    ground = trimesh.creation.box(extents=(4, 4, 0.2))
    ground.apply_translation((0, 0, -0.1))  # top face at z = 0
    return ground


def _riser(robot, ws, gap: float) -> CollisionWorld:
    """Flat ground with a 0.1 m step whose riser stands `gap` ahead of the front feet."""
    feet = ws.forward(np.array(robot.nominal_q))
    step = trimesh.creation.box(extents=(1, 4, 0.1))
    step.apply_translation((feet[0, 0] + gap + 0.5, 0, 0.05))
    return CollisionWorld(trimesh.util.concatenate([_ground(), step]))


def _check(robot, ws, world, feet=None, on=None):
    checker = StateValidityChecker(robot, ws, world)
    T, joints = robot.split_configuration(robot.nominal_q)
    if feet is None:
        feet = ws.forward(np.array(robot.nominal_q))
    on = np.ones(4, dtype=bool) if on is None else on
    return checker.check(T[:3, 3], T[:3, :3], feet, on, joints)


def test_a_foot_pressed_into_a_riser_is_refused():
    """b1's foot sphere (4 cm) 3 cm from a riser sits 1 cm inside it: a collision now, and
    the checker says 'foot'. The same stance on flat ground, or 6 cm from the riser, is fine."""
    b1 = load_robot("b1")
    ws = b1.workspace()
    q = np.array(b1.nominal_q)
    assert ws.collide(CollisionWorld(_ground()), q) == []
    assert _check(b1, ws, CollisionWorld(_ground())).valid
    world = _riser(b1, ws, 0.03)
    contacts = ws.collide(world, q)
    assert {c.link for c in contacts} == {"FL_foot", "FR_foot"}
    assert all(c.foot and c.obstacle is None for c in contacts)
    assert max(c.depth for c in contacts) > 0.005
    assert all(c.normal[0] < -0.4 for c in contacts)  # the riser pushes the feet back
    v = _check(b1, ws, world)
    assert not v.valid and v.reason == "foot"
    assert _check(b1, ws, _riser(b1, ws, 0.06)).valid


def test_a_foot_against_a_wall_beside_it_is_refused():
    go1 = load_robot("go1")
    ws = go1.workspace()
    feet = ws.forward(np.array(go1.nominal_q))
    # A low wall (a kerb) whose face is 1 cm from the rear-left foot's centre.
    wall = trimesh.creation.box(extents=(0.3, 0.1, 0.05))
    wall.apply_translation((feet[2, 0], feet[2, 1] + 0.01 + 0.05, 0.025))
    world = CollisionWorld(trimesh.util.concatenate([_ground(), wall]))
    contacts = ws.collide(world, np.array(go1.nominal_q))
    assert {c.link for c in contacts} == {"RL_foot"}
    assert _check(go1, ws, world).reason == "foot"


def test_a_foot_in_the_air_may_touch_nothing():
    """A foot that does not stand (swing, or no ground found) touching the ground is a
    collision; the same foot standing is not."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    low = np.array(go1.nominal_q)
    low[2] -= 0.005  # every foot 5 mm into the ground
    world = CollisionWorld(_ground())
    assert ws.collide(world, low) == []
    lifted = np.array([True, False, True, True])
    contacts = ws.collide(world, low, standing=lifted)
    assert contacts and {c.link for c in contacts} == {"FR_foot"}
    assert ws.collide_leg(world, low, 1, standing=True) == []
    assert ws.collide_leg(world, low, 1)


def test_tilted_ground_beyond_the_limit_is_not_stood_on():
    """The foot patch takes ground within MAX_STANDING_TILT_DEG of level, either way up."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    q = np.array(go1.nominal_q)
    q[2] -= 0.005
    for tilt, ok in ((MAX_STANDING_TILT_DEG - 5, True), (MAX_STANDING_TILT_DEG + 10, False)):
        # One big triangle per foot, tilted about x through the foot's lowest point.
        feet = ws.forward(np.array(go1.nominal_q)) - [0, 0, go1.sole_offset]
        a = np.radians(tilt)
        R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        tri = np.array([[-0.1, -0.1, 0], [0.1, -0.1, 0], [0, 0.1, 0]]) @ R.T
        verts = np.concatenate([tri + f for f in feet])
        faces = np.arange(12).reshape(4, 3)
        for flip in (False, True):
            world = CollisionWorld(vertices=verts, faces=faces[:, ::-1] if flip else faces)
            assert (ws.collide(world, q) == []) == ok, (tilt, flip)


def _dense_floor(centre: np.ndarray, z: float, n: int = 80, half: float = 0.08):
    xs = np.linspace(-half, half, n + 1)
    X, Y = np.meshgrid(xs + centre[0], xs + centre[1], indexing="ij")
    verts = np.c_[X.ravel(), Y.ravel(), np.full(X.size, z)]
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    faces = np.concatenate([np.c_[a, a + n + 1, a + 1], np.c_[a + 1, a + n + 1, a + n + 2]])
    return trimesh.Trimesh(verts, faces, process=False)


def test_shanks_are_cut_at_the_foot_and_dense_meshes_hide_nothing():
    """go1's calf box reaches into its foot: its tip belongs to the foot, the rest is checked
    with nothing forgiven. On a 2 mm floor mesh the foot touches dozens of triangles (all
    reported where nothing is forgiven, no longer 4 per pair) and stands; a thin slab through
    the calf higher up is a collision."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    names = [go.name for go in go1.checked.model.geometryObjects]
    assert "FL_calf_0/tip" in names and "FL_calf_0/shank" in names
    assert go1.checked.sole[names.index("FL_calf_0/tip")]
    assert not go1.checked.sole[names.index("FL_calf_0/shank")]
    q = np.array(go1.nominal_q)
    foot = ws.forward(q)[0]
    floor = _dense_floor(foot, go1.sole_offset - foot[2] + 0.005)  # the foot 5 mm into it
    world = CollisionWorld(floor)
    everything = ws.collide(world, q, ignore_feet=False)
    sole = [c for c in everything if c.foot and c.link in ("FL_foot", "FL_calf")]
    assert len(sole) > 8  # coal's old cap: 4 per pair
    assert ws.collide(world, q) == []
    data = go1.model.createData()
    pin.forwardKinematics(go1.model, data, q)
    knee = data.oMi[go1.legs[0].joint_ids[2]].translation
    for f in (0.3, 0.5, 0.7):  # of the way from the foot up to the knee
        slab = trimesh.creation.box(extents=(0.05, 0.05, 0.004))
        slab.apply_translation(foot + f * (knee - foot))
        hit = ws.collide(CollisionWorld(trimesh.util.concatenate([floor, slab])), q)
        assert hit and {c.link for c in hit} == {"FL_calf"} and not any(c.foot for c in hit)


@pytest.mark.parametrize("name", NAMES)
def test_each_shank_reaching_the_foot_is_cut_into_tip_and_shank(name):
    """One shank per leg reaches into the foot's contact ball on every built-in robot; its two
    pieces fill the shape exactly (volumes add up), the tip is the foot's, the rest is not."""
    from scipy.spatial import ConvexHull

    from hyperguider.robot.sole import polytope_points

    robot = load_robot(name)
    names = [go.name for go in robot.checked.model.geometryObjects]
    cut = [go for go in robot.geometry.geometryObjects if go.name + "/tip" in names]
    assert len(cut) == 4
    for go in cut:
        tip, shank = names.index(go.name + "/tip"), names.index(go.name + "/shank")
        assert robot.checked.sole[tip] and not robot.checked.sole[shank]
        whole = ConvexHull(polytope_points(go.geometry)).volume
        parts = [
            ConvexHull(np.asarray(robot.checked.model.geometryObjects[k].geometry.points())).volume
            for k in (tip, shank)
        ]
        assert sum(parts) == pytest.approx(whole, rel=1e-6) and min(parts) > 0


@pytest.mark.parametrize("name", NAMES)
def test_standing_is_free_of_self_collision_and_srdf_pairs_are_disabled(name):
    """No robot collides with itself standing, and every pair its SRDF disables is absent
    from the checked pairs (laikago, without an SRDF: its adjacent links)."""
    robot = load_robot(name)
    ws = robot.workspace()
    assert ws.self_collisions(np.array(robot.nominal_q)) == ()
    pairs = robot.self_pairs
    checked = pairs.link_pairs()
    assert checked  # legs against legs and the trunk are checked
    assert all(robot.geometry_leg[cp.first] >= 0 or robot.geometry_leg[cp.second] >= 0
               for cp in pairs.model.collisionPairs)  # fmt: skip
    srdf = srdf_file(robot.urdf_path)
    assert (srdf is None) == (name == "laikago")
    if srdf is None:  # adjacency instead: a hip never collides with the trunk it hangs on
        trunk = robot.geometry_links[0]
        assert not any(trunk in p and any("hip" in x for x in p) for p in checked)
        return
    assert not checked & _srdf_pairs(srdf)


def _srdf_pairs(path) -> set[tuple[str, str]]:
    return {
        tuple(sorted((d.get("link1"), d.get("link2"))))
        for d in ET.parse(path).getroot().iter("disable_collisions")
    }


@pytest.mark.parametrize("name", ["go1", "anymal_c", "hyq"])
def test_a_pair_the_srdf_disables_is_not_reported(name):
    """Standing, every shape pair collided (pinocchio's addAllCollisionPairs) finds pairs
    touching that the SRDF disables (a thigh and its calf at the knee); self_collisions
    reports none of them."""
    robot = load_robot(name)
    q = np.array(robot.nominal_q)
    gm = pin.GeometryModel()
    for go in robot.geometry.geometryObjects:
        gm.addGeometryObject(go)
    gm.addAllCollisionPairs()
    gd = pin.GeometryData(gm)
    pin.computeCollisions(robot.model, robot.model.createData(), gm, gd, q, False)
    links = robot.geometry_links
    touching = {
        tuple(sorted((links[cp.first], links[cp.second])))
        for k, cp in enumerate(gm.collisionPairs)
        if gd.collisionResults[k].isCollision()
    }
    disabled = _srdf_pairs(srdf_file(robot.urdf_path))
    assert touching & disabled
    assert robot.workspace().self_collisions(q) == ()
    assert not robot.self_pairs.link_pairs() & disabled


def test_crossed_legs_are_a_self_collision():
    """go1's front feet put on each other's side: the lower legs cross, and the checker
    refuses the state with 'self_collision' naming both legs."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    world = CollisionWorld(_ground())
    feet = ws.forward(np.array(go1.nominal_q))
    feet[0, 1], feet[1, 1] = -0.05, 0.05
    v = _check(go1, ws, world, feet)
    assert not v.valid and v.reason == "self_collision" and v.legs == (0, 1)
    T, _ = go1.split_configuration(go1.nominal_q)
    joints, ok = ws.full_ik(T, feet)
    assert ok.all()
    hits = ws.self_collisions(go1.configuration(T, joints))
    assert hits and any(set(c.legs) == {0, 1} for c in hits)
    assert all(c.depth >= 0 and c.point.shape == (3,) for c in hits)


def _steep_part(mesh: trimesh.Trimesh) -> CollisionWorld:
    """Only the scene's risers and walls (triangles more than 30° from level), as a world."""
    steep = np.abs(mesh.face_normals[:, 2]) < np.cos(np.radians(MAX_STANDING_TILT_DEG))
    return CollisionWorld(vertices=mesh.vertices, faces=mesh.faces[steep])


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_stairs10_paths_keep_feet_out_of_risers_and_legs_apart(name):
    """Every robot's converged stairs10 path: no state collides with itself, and no foot's
    sole is more than 5 mm inside a riser (checked against the risers alone, feet not
    forgiven)."""
    from hyperguider import Session

    with Session("stairs10", name, autoplan=False) as s:
        result = s.learn(10)
        assert result.converged and result.iterations[-1].reached_goal
        robot = s.robot
        ws = robot.workspace()
        risers = _steep_part(s.world.mesh)
        worst = 0.0
        for st in s.snapshot().result.states:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = st.rotation, st.position
            q = robot.configuration(T, np.asarray(st.joints).reshape(-1))
            assert ws.self_collisions(q) == ()
            feet = [c.depth for c in ws.collide(risers, q, ignore_feet=False) if c.foot]
            worst = max([worst, *feet])
        assert worst <= 0.005


def test_an_unreadable_srdf_is_a_clear_error(tmp_path):
    """A URDF with a broken SRDF beside it: one RobotError naming the file."""
    import shutil

    from hyperguider.errors import RobotError
    from hyperguider.robot import urdf_path
    from hyperguider.robot.self_collision import SelfCollisionPairs

    go1 = load_robot("go1")
    (tmp_path / "urdf").mkdir()
    (tmp_path / "srdf").mkdir()
    urdf = tmp_path / "urdf" / "go1.urdf"
    shutil.copy(urdf_path("go1"), urdf)
    (tmp_path / "srdf" / "go1.srdf").write_text("<robot")
    with pytest.raises(RobotError, match=r"cannot read the SRDF .*go1\.srdf"):
        SelfCollisionPairs(go1.model, go1.geometry, go1.geometry_links, go1.geometry_leg, urdf, [])


def test_a_planted_sole_sunk_past_the_crawl_limit_is_refused():
    """The crawl refuses a standing sole deeper than MAX_STANCE_SOLE_DEPTH in the ground (a
    tilting ANYmal shank sank a planted foot 9 mm, past the validator's 5 mm): the same
    stance 1 mm shallower than the limit stands, and the trot's check forgives both."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    world = CollisionWorld(_ground())
    checker = StateValidityChecker(go1, ws, world)
    T, joints = go1.split_configuration(go1.nominal_q)
    joints = np.asarray(joints, dtype=float).reshape(4, 3)
    feet = ws.forward(np.array(go1.nominal_q))
    on = np.ones(4, dtype=bool)
    for sunk, ok in ((MAX_STANCE_SOLE_DEPTH - 0.001, True), (MAX_STANCE_SOLE_DEPTH + 0.001, False)):
        q = np.array(go1.nominal_q)
        q[2] -= sunk
        assert ws.collide(world, q) == []
        deep = ws.collide(world, q, sole_depth=MAX_STANCE_SOLE_DEPTH)
        assert (deep == []) == ok, sunk
        assert all(c.foot and c.depth > MAX_STANCE_SOLE_DEPTH for c in deep)
        down = np.array([0.0, 0.0, sunk])
        p, f = T[:3, 3] - down, feet - down
        assert checker.check(p, T[:3, :3], f, on, joints.reshape(-1)).valid
        state = RobotState(p, T[:3, :3], joints, f, on, -1)
        v = checker.check_crawl(state)
        assert v.valid == ok, (sunk, v.reason)
        if not ok:
            assert v.reason == "foot" and v.push[2] > 0  # pushed up, out of the ground


def test_a_shank_near_the_scene_is_refused_with_a_clearance():
    """With `clearance` the crawl keeps the legs' non-sole shapes that far from the scene: a
    wall piece a few mm from go1's calf touches nothing, is within 1 cm of it, and the crawl
    with a 1 cm clearance refuses the stance (with none it stands)."""
    go1 = load_robot("go1")
    ws = go1.workspace()
    q = np.array(go1.nominal_q)
    foot = ws.forward(q)[0]
    data = go1.model.createData()
    pin.forwardKinematics(go1.model, data, q)
    knee = data.oMi[go1.legs[0].joint_ids[2]].translation
    mid = foot + 0.5 * (knee - foot)

    def world_at(dx: float) -> CollisionWorld:
        wall = trimesh.creation.box(extents=(0.004, 0.05, 0.02))
        wall.apply_translation(mid + [dx, 0, 0])
        return CollisionWorld(trimesh.util.concatenate([_ground(), wall]))

    dx = 0.0
    while ws.collide(world_at(dx), q):  # step the wall forward until it clears the calf
        dx += 0.001
    world = world_at(dx + 0.004)  # 4-5 mm from the calf
    assert ws.collide(world, q) == []
    near = ws.near(world, q, 0.01)
    assert near and {c.link for c in near} == {"FL_calf"}
    assert ws.near(world, q, 0.001) == []
    assert ws.near(world_at(dx + 0.03), q, 0.01) == []
    T, joints = go1.split_configuration(go1.nominal_q)
    state = RobotState(
        T[:3, 3], T[:3, :3], np.reshape(joints, (4, 3)), ws.forward(q), np.ones(4, bool), -1
    )
    assert StateValidityChecker(go1, ws, world).check_crawl(state).valid
    v = StateValidityChecker(go1, ws, world, clearance=0.01).check_crawl(state)
    assert v.reason == "collision" and v.push[0] < 0  # pushed back, away from the wall
