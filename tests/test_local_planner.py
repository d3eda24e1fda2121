"""The paper's local planner (IV.B) and learning loop (V.A) on real robots and scenes."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hyperguider import Session
from hyperguider.mapping import ActionWeights, BoxObstacle, PositionWeights, action_index
from hyperguider.planning.learning import learn
from hyperguider.planning.local_planner import RobotState, _heading_frame
from hyperguider.pose import Pose


@pytest.fixture(scope="module")
def stairs():
    with Session("stairs10", autoplan=False) as s:
        yield s


def _planner(session):
    return session.world.local_planner(session.params)


def _run(session, lp, pos, act):
    st, w = session.state, session.world
    return lp.run(
        st.start,
        st.goal,
        w.global_planner(),
        [w.snap(st.goal, "goal")],
        w.snap(st.start, "start"),
        w.weights_for_search(pos),
        act,
    )


def test_heading_frame_has_no_roll_and_clamped_pitch():
    R = _heading_frame(np.array([1.0, 1.0, 5.0]), np.eye(3), math.radians(25))
    assert np.allclose(R.T @ R, np.eye(3))
    # y axis horizontal (built from world z): no roll.
    assert abs(R[2, 1]) < 1e-12
    pitch = math.asin(R[2, 0])
    assert pitch == pytest.approx(math.radians(25))
    yaw = math.atan2(R[1, 0], R[0, 0])
    assert yaw == pytest.approx(math.pi / 4)


def test_start_state_stands_on_the_ground(stairs):
    lp = _planner(stairs)
    s0 = lp.initial_state(stairs.state.start)
    assert s0.on_surface.all() and s0.swing == -1
    assert s0.as_vector().shape == (18,)
    # Feet at the ground (the sole sits sole_offset above it).
    assert np.allclose(s0.feet[:, 2], stairs.robot.sole_offset, atol=1e-6)
    valid, d, why = lp.validate(s0)
    assert valid is not None and why == "" and not d.any()


def test_validity_rules(stairs):
    lp = _planner(stairs)
    s0 = lp.initial_state(stairs.state.start)
    h_th = lp.h_th
    # Trunk lifted far above the feet: IK fails, d points down by drop_gain * h_th.
    high = RobotState(s0.position + [0, 0, 0.3], s0.rotation, s0.joints, s0.feet, s0.on_surface, -1)
    valid, d, why = lp.validate(high)
    assert valid is None and why == "ik"
    assert np.allclose(d, [0, 0, -h_th * stairs.params.drop_gain])
    # Two feet off any surface: invalid for support.
    off = s0.on_surface.copy()
    off[:2] = False
    valid, d, why = lp.validate(RobotState(s0.position, s0.rotation, s0.joints, s0.feet, off, -1))
    assert valid is None and why == "support"


def test_collision_repulsion_points_away_from_the_obstacle():
    with Session("stairs10", autoplan=False) as s:
        start = s.state.start.xyz
        # A wall touching the robot's left side (+y): contacts push it toward -y.
        s.world.sync_obstacles(
            {1: BoxObstacle((start[0], start[1] + 0.17, start[2]), (1.0, 0.1, 0.6), 0.0)}
        )
        lp = s.world.local_planner(s.params)
        feet = s.robot.nominal_feet_in_trunk + start
        feet[:, 2] = s.robot.sole_offset
        joints = s.robot.nominal_joints.reshape(4, 3)
        cand = RobotState(start, np.eye(3), joints, feet, np.ones(4, bool), -1)
        valid, d, why = lp.validate(cand)
        assert valid is None and why == "collision"
        assert d[1] < 0 and abs(d[1]) > abs(d[0])


def test_propagation_clamps_translation_and_rotation(stairs):
    lp = _planner(stairs)
    prm = stairs.params
    s0 = lp.initial_state(stairs.state.start)
    target = s0.position + [1.0, 0.5, 0.0]
    frame = _heading_frame(target - s0.position, s0.rotation, prm.max_pitch)
    cand, acc, step, dp, dr = lp.propagate(s0, target, frame, np.zeros(4))
    assert np.linalg.norm(cand.position - s0.position) == pytest.approx(prm.step_max)
    angle = np.linalg.norm(pin.log3(s0.rotation.T @ cand.rotation))
    assert angle <= prm.rot_max + 1e-9
    # The gait lifts exactly one leg, the others keep their world positions.
    assert 0 <= cand.swing < 4
    still = [k for k in range(4) if k != cand.swing]
    assert np.allclose(cand.feet[still], s0.feet[still])


def test_local_path_is_valid_and_learns_from_invalid_states(stairs):
    lp = _planner(stairs)
    pos, act = PositionWeights(), ActionWeights()
    res = _run(stairs, lp, pos, act)
    assert res.reached_goal, res.partial_reason
    prm = stairs.params
    # Every kept state is valid and consecutive states respect the clamps.
    for a, b in zip(res.states, res.states[1:], strict=False):
        assert np.linalg.norm(b.position - a.position) <= prm.step_max + 1e-9
        assert b.on_surface.sum() >= 3
    for s in res.states[:: max(1, len(res.states) // 25)]:
        valid, _, why = lp.validate(s)
        assert valid is not None, why
    assert np.linalg.norm(res.states[-1].position - stairs.state.goal.xyz) < prm.step_max
    # Each invalidation raised the action weight g_{i-1} -> g_i and the positional weight of g_i.
    assert res.requests == 1 + len(res.invalidations) >= 2
    for inv in res.invalidations:
        assert pos.get(inv.cell) > 0
        if inv.previous != inv.cell:
            key = (inv.previous, action_index(np.subtract(inv.cell, inv.previous)))
            assert act.get(key) > 0


def test_learning_loop_has_the_papers_shape(stairs):
    lp = _planner(stairs)
    pos, act = PositionWeights(), ActionWeights()
    result = learn(lambda: _run(stairs, lp, pos, act), pos, act, max_iterations=10)
    its = result.iterations
    assert result.converged
    assert all(it.reached_goal for it in its)
    req = [it.requests for it in its]
    # Iteration 1 makes the most requests; they fall to the minimum (the first plan only).
    assert req[0] == max(req) and req[0] > 1
    assert req[-1] == 1
    assert its[-1].path_states == its[-2].path_states
    # Weights only accumulate.
    counts = [it.position_weights for it in its]
    assert counts == sorted(counts) and counts[0] > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("robot", "scene"),
    [("a1", "stairs10"), ("anymal_c", "stairs10"), ("solo12", "stairs10-low")],
)
def test_other_robots_reach_the_goal(robot, scene):
    with Session(scene, robot, autoplan=False) as s:
        result = s.learn(3)
        assert result.iterations[-1].reached_goal, result.iterations[-1].partial_reason


def test_start_the_robot_cannot_stand_on_is_reported(stairs):
    lp = _planner(stairs)
    from hyperguider import InvalidPoseError

    with pytest.raises(InvalidPoseError):
        lp.initial_state(Pose((-1.0, 0.0, 0.9), 0.0))


def test_iteration_budget_returns_the_partial_path_reported_as_partial():
    from hyperguider import LocalPlannerParams

    with Session("stairs10", autoplan=False, params=LocalPlannerParams(time_budget_s=0.05)) as s:
        result = s.learn(1)
        it = result.iterations[0]
        assert not it.reached_goal
        assert "time budget" in it.partial_reason
        # The best path so far is kept and shown, and the session says it is partial.
        assert 1 < it.path_states == len(s.result.states)
        assert s.status[0] == "error" and "goal not reached" in s.status[1]
