"""The quasi-static crawl (`LocalPlannerParams(gait="crawl")`) and the validity rules that make
its plan a motion: quasi-static balance, joint continuity (no knee flips of a planted leg), no
foot without ground, and the sampling of the motion between states (planning/balance.py,
planning/motion.py, planning/crawl.py, planning/validity.py). go1 only, with bounded states,
except where a rule needs another robot's joint limits."""

from __future__ import annotations

import dataclasses

import coal
import numpy as np
import pinocchio as pin
import pytest

from hyperguider import LocalPlannerParams, Session
from hyperguider.mapping import BoxObstacle
from hyperguider.planning.balance import inward, stance_margin, support_margin
from hyperguider.planning.local_planner import RobotState
from hyperguider.planning.motion import pose_steps, swing_points
from hyperguider.robot import CollisionWorld, list_robots, load_robot

CRAWL = LocalPlannerParams(gait="crawl", time_budget_s=None)
"""The crawl, bounded by states (`max_states`), never by the clock."""


@pytest.fixture(scope="module")
def go1():
    with Session("stairs10", autoplan=False, params=CRAWL) as s:
        lp = s.world.local_planner(s.params)
        yield s, lp, lp.initial_state(s.state.start)


def test_support_margin_is_the_distance_to_the_nearest_edge():
    feet = np.array([[0.2, 0.1, 0], [0.2, -0.1, 0], [-0.2, 0.1, 0], [-0.2, -0.1, 0]])
    assert support_margin(feet, np.zeros(3)) == pytest.approx(0.1)
    assert support_margin(feet, np.array([0.0, 0.15])) == pytest.approx(-0.05)
    # Without the front-left foot the centre lies on the diagonal; `inward` moves it 2 cm in.
    tri = feet[1:]
    assert support_margin(tri, np.zeros(2)) == pytest.approx(0.0, abs=1e-12)
    move = inward(tri, np.zeros(2), 0.02)
    assert support_margin(tri, move) == pytest.approx(0.02)
    assert np.linalg.norm(move) == pytest.approx(0.02)
    assert support_margin(feet[:2], np.zeros(2)) == -np.inf


def test_every_builtin_robot_gets_the_full_margin_and_small_stances_less():
    for name, _ in list_robots():
        assert stance_margin(load_robot(name).nominal_feet_in_trunk, 0.02) == 0.02, name
    tiny = np.array([[0.05, 0.03, 0], [0.05, -0.03, 0], [-0.05, 0.03, 0], [-0.05, -0.03, 0]])
    assert 0 < stance_margin(tiny, 0.02) < 0.01


def test_a_state_with_the_centre_of_mass_moved_out_is_refused(go1):
    s, lp, s0 = go1
    assert lp.check(s0).valid
    # The front-left foot up 4 cm over a trunk that has not shifted: the centre of mass lies
    # on the diagonal of the other three feet, short of the margin.
    feet = s0.feet.copy()
    feet[0, 2] += 0.04
    on = np.array([False, True, True, True])
    lifted = RobotState(s0.position, s0.rotation, s0.joints, feet, on, 0, s0.feet[0], True)
    v = lp.check(lifted)
    assert v.reason == "balance"
    # The push goes toward the triangle's inside: away from the lifted foot.
    assert v.push @ (s0.feet[0] - s0.position) < 0 and v.push[2] == 0
    # Moved inside the triangle, the same lift is balanced.
    support = s0.feet[1:]
    p = lp.checker.balanced_position(s0.position, s0.rotation, feet, support, s0.joints, 0.025)
    assert lp.check(dataclasses.replace(lifted, position=p)).valid


def test_a_foot_with_no_ground_fails_the_state(go1):
    s, lp, s0 = go1
    off = s0.on_surface.copy()
    off[2] = False
    v = lp.check(RobotState(s0.position, s0.rotation, s0.joints, s0.feet, off, -1))
    assert v.reason == "support" and v.legs == (2,)
    # A swing planned onto no ground fails too: no foot lands unchecked.
    feet = s0.feet.copy()
    feet[0, 2] += 0.04
    on = np.array([False, True, True, True])
    nowhere = RobotState(s0.position, s0.rotation, s0.joints, feet, on, 0, s0.feet[0], False)
    v = lp.check(nowhere, previous=s0)
    assert v.reason == "support" and v.legs == (0,)


def test_a_planted_foot_that_slides_is_refused(go1):
    """A state whose standing foot moved 3 cm from where it stood in the state before: the
    joints would solve it, but a planted foot never slides."""
    s, lp, s0 = go1
    feet = s0.feet.copy()
    feet[2, 0] += 0.03
    slid = RobotState(s0.position, s0.rotation, s0.joints, feet, s0.on_surface.copy(), -1)
    assert lp.check(slid).valid  # as a first state it stands
    v = lp.check(slid, previous=s0)
    assert v.reason == "support" and v.legs == (2,)


def _flat_world(*extra):
    import trimesh

    ground = trimesh.creation.box(extents=(4, 4, 0.2))
    ground.apply_translation((0, 0, -0.1))
    return CollisionWorld(trimesh.util.concatenate([ground, *extra]))


def _nominal_state(robot, ws) -> RobotState:
    T, joints = robot.split_configuration(robot.nominal_q)
    feet = ws.forward(np.array(robot.nominal_q))
    return RobotState(T[:3, 3], T[:3, :3], np.asarray(joints).reshape(4, 3), feet,
                      np.ones(4, dtype=bool), -1)  # fmt: skip


def test_the_crawl_checker_refuses_a_foot_in_a_riser_and_crossed_legs():
    """The crawl's checks (`check_crawl`) hold the strict-foot and self-collision rules: b1's
    feet 1 cm inside a riser fail as 'foot'; go1's front feet put on each other's side fail
    as 'self_collision'. Both stances pass on flat ground, uncrossed."""
    import trimesh

    from hyperguider.planning.validity import StateValidityChecker

    b1 = load_robot("b1")
    ws = b1.workspace()
    s = _nominal_state(b1, ws)
    assert StateValidityChecker(b1, ws, _flat_world()).check_crawl(s).valid
    step = trimesh.creation.box(extents=(1, 4, 0.1))
    step.apply_translation((s.feet[0, 0] + 0.03 + 0.5, 0, 0.05))  # riser 3 cm ahead, r = 4 cm
    assert StateValidityChecker(b1, ws, _flat_world(step)).check_crawl(s).reason == "foot"

    go1 = load_robot("go1")
    ws = go1.workspace()
    s = _nominal_state(go1, ws)
    checker = StateValidityChecker(go1, ws, _flat_world())
    assert checker.check_crawl(s).valid
    feet = s.feet.copy()
    feet[0, 1], feet[1, 1] = -0.05, 0.05
    v = checker.check_crawl(dataclasses.replace(s, feet=feet))
    assert v.reason == "self_collision" and v.legs == (0, 1)
    # With no scene contact to push from, the push leads back over the standing feet.
    ahead = dataclasses.replace(s, feet=feet, position=s.position + [0.04, 0.0, 0.0])
    v = checker.check_crawl(ahead)
    assert v.reason == "self_collision" and v.push[0] < -0.9 and v.push[2] == 0


def test_a_knee_flip_of_a_planted_leg_is_refused():
    """solo12's joint limits admit either knee branch: the IK may find the other one, and
    only a first state (no leg planted yet) may take it."""
    with Session("stairs10", "solo12", autoplan=False, params=CRAWL) as s:
        lp = s.world.local_planner(s.params)
        s0 = lp.initial_state(s.state.start)
        moved = dataclasses.replace(s0, position=s0.position + [0.01, 0, 0])
        assert lp.validate(moved, s0)[0] is not None
        # The same move, with the seed of the front-left leg on the other knee branch.
        seed = s0.joints.copy()
        seed[0, 1:] *= -1
        flipped = dataclasses.replace(moved, joints=seed)
        v = lp.check(flipped)
        assert v.valid and np.sign(v.joints[2]) != np.sign(s0.joints[0, 2])  # a first state
        v = lp.check(flipped, previous=s0)
        assert v.reason == "continuity" and v.legs == (0,)


def test_the_motion_between_states_is_checked(go1):
    s, lp, s0 = go1
    # A trunk move of 2 cm is sampled at 1 cm (or finer where it turns).
    T = s0.rotation
    assert pose_steps(s0.position, T, s0.position + [0.02, 0, 0], T, 0.3, 0.01) == 2
    # Points of a swing lie at most 1 cm apart, from just above lift-off to the touch-down.
    lift = np.zeros(3)
    land = np.array([0.12, 0.0, 0.1])
    pts, progress, apex = swing_points(lift, 0.15, land, 0.01)
    gaps = np.linalg.norm(np.diff(np.vstack([lift, pts]), axis=0), axis=1)
    assert gaps.max() <= 0.01 + 1e-12 and np.allclose(pts[-1], land)
    assert np.allclose(pts[apex], [0.06, 0, 0.15]) and progress[apex] == 1.0
    assert np.all(np.diff(progress) >= 0) and progress[0] < 0.1
    # Between two states the robot is checked at interpolated configurations: a 6 cm trunk
    # move with the feet planted, at every centimetre on the way.
    far = dataclasses.replace(s0, position=s0.position + [0.06, 0, 0])
    far_ok, _, why = lp.validate(far, None)
    assert far_ok is not None, why
    seen = []
    collide = lp.ws.collide

    def spy(world, q, **kw):
        seen.append(float(q[0]))
        return collide(world, q, **kw)

    lp.ws.collide = spy
    try:
        assert lp.check(far_ok, previous=s0).valid
    finally:
        del lp.ws.collide
    seen = [x for x in seen if not np.isclose(x, far_ok.position[0])]  # the state itself
    x = np.sort(np.r_[seen, s0.position[0], far_ok.position[0]])
    assert len(seen) == 5 and np.diff(x).max() <= 0.01 + 1e-9


def shifted(lp, s0, leg):
    """`s0` with the trunk moved so that the centre of mass lies inside the triangle of the
    three feet other than `leg`, as a body shift does before that leg swings."""
    support = np.delete(s0.feet, leg, axis=0)
    margin = lp.checker.margin + lp.params.balance_slack
    p = lp.checker.balanced_position(s0.position, s0.rotation, s0.feet, support, s0.joints, margin)
    state, _, why = lp.validate(dataclasses.replace(s0, position=p), s0)
    assert state is not None, why
    return state


@pytest.mark.parametrize("where", ["lift-off", "touch-down"])
def test_swing_is_checked_along_its_whole_way(go1, where):
    stairs, lp, start = go1
    s0 = shifted(lp, start, 0)
    lift = s0.feet[0].copy()
    land = lift + [0.12, 0.0, 0.0]
    path, apex = lp.terrain.swing_arc(lift, land, 0.04, stairs.robot.sole_offset, 5)
    assert apex[2] == pytest.approx(lift[2] + 0.04)
    assert np.all(path[:, 2] > lift[2]) and np.all(np.diff(path[:, 0]) >= 0)
    feet = s0.feet.copy()
    feet[0] = apex
    on = np.array([False, True, True, True])
    cand = RobotState(s0.position, s0.rotation, s0.joints, feet, on, 0, land, True)
    v = lp.check(cand, previous=s0)
    assert v.valid, v.reason
    # The touch-down joints come from the checked swing and put the foot on its touch-down.
    assert np.allclose(lp.robot.feet_in_trunk(np.r_[v.landing, v.joints[3:]])[0],
                       (land - s0.position) @ s0.rotation, atol=1e-5)  # fmt: skip
    # A thin bar 3 cm above the lift-off or the touch-down point, under the apex: the state
    # (the foot at its apex over the middle of the step) is clear of it, the foot's way up
    # or down is not.
    at = lift if where == "lift-off" else land
    bar = BoxObstacle((at[0], at[1], at[2] + 0.03), (0.01, 0.2, 0.01), 0.0)
    w = stairs.world
    w.sync_obstacles({1: bar})
    try:
        lp2 = w.local_planner(stairs.params)
        assert lp2.check(cand).valid  # the state itself is clear ...
        v = lp2.check(cand, previous=s0)
        assert v.reason == "swing" and v.legs == (0,)  # ... its swing is not
    finally:
        w.sync_obstacles({})


def test_the_crawl_shifts_the_body_before_a_leg_lifts(go1):
    stairs, lp, s = go1
    prm = stairs.params
    target = s.position + [1.0, 0.5, 0.0]
    # Past rot_max in yaw and pitch (at a pitch of -0.4 the hind-right swing touches the robot
    # itself: self_collision, a rule this walk does not test).
    frame = pin.rpy.rpyToMatrix(0.0, -0.1, 0.5)
    acc = np.zeros(4)
    kinds = []
    for _ in range(12):
        cand, acc, path, dp, dr = lp.propagate(s, target, frame, acc)
        assert path is None  # the crawl's checker samples the whole swing itself
        assert np.linalg.norm(cand.position - s.position) <= prm.step_max + 1e-9
        assert np.linalg.norm(pin.log3(s.rotation.T @ cand.rotation)) <= prm.rot_max + 1e-9
        nxt, _, why = lp.validate(cand, s)
        assert nxt is not None, why
        if s.swing >= 0:  # a touch-down: the foot lands where planned, the trunk holds still
            assert nxt.swing == -1 and np.allclose(nxt.feet[s.swing], s.touchdown)
            assert np.allclose(nxt.position, s.position) and nxt.on_surface.all()
            kinds.append("down")
        elif nxt.swing >= 0:
            # One leg lifts, the others keep their world positions, the lifted one shows at
            # its apex with a touch-down planned, over a centre of mass inside the others.
            leg = nxt.swing
            still = [k for k in range(4) if k != leg]
            assert np.allclose(nxt.feet[still], s.feet[still]) and nxt.touchdown is not None
            assert nxt.feet[leg, 2] > s.feet[leg, 2]
            assert lp.checker.balance_margin(s, s.feet[still]) >= lp.checker.margin
            kinds.append("swing")
        else:
            assert nxt.on_surface.all() and np.allclose(nxt.feet, s.feet)
            kinds.append("shift" if nxt.next_swing >= 0 else "walk")
        s = nxt
    # From a square stance the centre of mass lies on the diagonals: the first leg waits for
    # a shift, and every swing is followed by a touch-down.
    assert kinds[0] == "shift" and "swing" in kinds
    for a, b in zip(kinds, kinds[1:], strict=False):
        assert (a == "swing") == (b == "down")


def test_the_stride_rule_shortens_the_step_before_a_lagging_leg_runs_out_of_reach(go1):
    """The trunk steps on only as far as every standing foot, `stride_margin` farther behind,
    stays within reach (`CrawlGait._within_stride`): walking the trunk ahead of its feet, the
    step shrinks while the legs still reach the feet, and never with the rule off."""
    stairs, lp, s0 = go1
    step = np.array([lp.params.step_max, 0.0, 0.0])
    assert np.allclose(lp._within_stride(s0, s0.position + step, s0.rotation), s0.position + step)
    shortened = None
    for lag in np.arange(0.0, 0.4, 0.01):
        ahead = dataclasses.replace(s0, position=s0.position + [lag, 0.0, 0.0])
        joints, ok = lp.ws.full_ik(lp.checker.trunk_pose(ahead.position, s0.rotation), s0.feet,
                                   s0.joints.reshape(-1))  # fmt: skip
        assert ok.all(), f"the legs ran out of reach at a {lag:.2f} m lag before the rule acted"
        ahead = dataclasses.replace(ahead, joints=joints.reshape(4, 3))
        got = lp._within_stride(ahead, ahead.position + step, s0.rotation)
        if not np.allclose(got, ahead.position + step):
            shortened = got - ahead.position
            break
    assert shortened is not None and np.linalg.norm(shortened) < np.linalg.norm(step)
    off = dataclasses.replace(lp.params, stride_margin=0.0)
    lp_off = stairs.world.local_planner(off)
    assert np.allclose(lp_off._within_stride(ahead, ahead.position + step, s0.rotation),
                       ahead.position + step)  # fmt: skip


def test_min_stride_puts_a_foothold_ahead_of_where_the_foot_stood(go1):
    """HyQ walked in place: each front swing shifts its trunk back over the hind feet, and a
    foothold placed under that trunk's hip lands where the foot stood. With `min_stride` a
    swing lands at least that share of the standing height ahead of its foot; without it,
    a foot standing ahead of its nominal foothold swings back."""
    stairs, lp, s0 = go1
    lead = np.array([lp.params.step_lead, 0.0, 0.0])
    back = s0.position - [0.1, 0.0, 0.0]  # the trunk shifted 10 cm back to lift a front foot
    h = lp.robot.standing_height
    swings = {}
    for share in (0.0, 0.2):
        planner = stairs.world.local_planner(dataclasses.replace(lp.params, min_stride=share))
        swings[share] = planner._swing_state(s0, back, s0.rotation, 0, lead).touchdown
    assert swings[0.0][0] < s0.feet[0, 0]
    assert swings[0.2][0] >= s0.feet[0, 0] + 0.2 * h - 1e-6


def test_a_planted_anymal_foot_keeps_its_sphere_on_the_ground_as_the_shank_tilts():
    """ANYmal's foot frame lies 2.3 cm below its sphere's centre. Planted at the frame, the
    sphere swung with the shank and rolled into the tread as the trunk moved (up to 9 mm on
    stairs10), and the crawl's stance sole-depth rule then stopped both ANYmals short of the
    goal. The foot point is now the sphere's centre (`legs.ball_feet`): however the trunk
    pitches over a planted foot, the sphere's lowest point stays `sole_offset` below it."""
    for name in ("anymal_b", "anymal_c"):
        robot = load_robot(name)
        leg = robot.legs[0]
        last = [go for go in robot.geometry.geometryObjects if go.parentJoint == leg.joint_ids[2]]
        balls = [go for go in last if isinstance(go.geometry, coal.Sphere)]
        assert np.allclose(leg.foot_offset, balls[0].placement.translation)
        assert robot.sole_offset == pytest.approx(balls[0].geometry.radius, abs=1e-6)
        with Session("stairs10", name, autoplan=False, params=CRAWL) as s:
            lp = s.world.local_planner(s.params)
            s0 = lp.initial_state(s.state.start)
            data, gdata = robot.model.createData(), pin.GeometryData(robot.geometry)
            bottoms = []
            for pitch in (-0.2, 0.0, 0.2, 0.35):  # the shank tilts over the planted foot
                R = s0.rotation @ pin.rpy.rpyToMatrix(0.0, pitch, 0.0)
                q3, ok = lp.ws.leg_ik(0, R.T @ (s0.feet[0] - s0.position), s0.joints[0])
                assert ok
                joints = s0.joints.reshape(-1).copy()
                joints[:3] = q3
                q = robot.configuration(lp.checker.trunk_pose(s0.position, R), joints)
                bottoms.append(s0.feet[0, 2] - robot.sole_drops(q, data, gdata)[0])
                assert np.allclose(lp.ws.forward(q)[0], s0.feet[0], atol=1e-5)
            assert np.ptp(bottoms) < 2e-4
    # A foot centred on its frame (go1's) keeps its foot point and its foothold as planned.
    go1 = load_robot("go1")
    assert all(not leg.ball_shift.any() for leg in go1.legs)
    with Session("stairs10", autoplan=False, params=CRAWL) as s:
        lp = s.world.local_planner(s.params)
        s0 = lp.initial_state(s.state.start)
        assert np.array_equal(lp._on_sole(s0.position, R, 0, s0.feet[0], s0.joints), s0.feet[0])


def test_the_gait_is_one_parameter_the_cli_sets():
    from hyperguider.cli import build_parser
    from hyperguider.planning.local_types import CRAWL_TIME_BUDGET_S, GUARD_S, gait_params

    assert LocalPlannerParams().gait == "paper" and LocalPlannerParams().time_budget_s is None
    with pytest.raises(ValueError, match="gait"):
        LocalPlannerParams(gait="trot")
    for cmd in ("plan", "simulate"):
        args = build_parser().parse_args([cmd, "--gait", "crawl"])
        prm = gait_params(args.gait)
        assert prm.gait == "crawl" and prm.time_budget_s == CRAWL_TIME_BUDGET_S
        paper = gait_params(build_parser().parse_args([cmd]).gait)
        assert paper == LocalPlannerParams(time_budget_s=GUARD_S)
