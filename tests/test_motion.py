"""The validity rules that make a plan a motion: quasi-static balance, joint continuity (no
knee flips of a planted leg), no foot without ground, and the sampling of the motion between
states (planning/balance.py, planning/motion.py, planning/validity.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hyperguider import Session
from hyperguider.planning.balance import inward, stance_margin, support_margin
from hyperguider.planning.local_planner import RobotState
from hyperguider.planning.motion import pose_steps, swing_points
from hyperguider.robot import list_robots, load_robot


@pytest.fixture(scope="module")
def go1():
    with Session("stairs10", autoplan=False) as s:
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
    v = lp.check(nowhere, s0)
    assert v.reason == "support" and v.legs == (0,)


def test_a_knee_flip_of_a_planted_leg_is_refused():
    """solo12's joint limits admit either knee branch: the IK may find the other one, and
    only a first state (no leg planted yet) may take it."""
    with Session("stairs10", "solo12", autoplan=False) as s:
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
        v = lp.check(flipped, s0)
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
    collides = lp.ws.collides

    def spy(world, q, **kw):
        seen.append(float(q[0]))
        return collides(world, q, **kw)

    lp.ws.collides = spy
    try:
        assert lp.check(far_ok, s0).valid
    finally:
        del lp.ws.collides
    x = np.sort(np.r_[seen, s0.position[0], far_ok.position[0]])
    assert len(seen) == 5 and np.diff(x).max() <= 0.01 + 1e-9
