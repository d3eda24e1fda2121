"""The local planner (paper IV.B), its validity checker and the learning loop (V.A), on real
robots and scenes, checked where it matters by the independent path validator."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pinocchio as pin
import pytest
from path_validator import PathValidator, states_document

from hyperguider import InvalidPoseError, LocalPlannerParams, Session
from hyperguider.mapping import ActionWeights, BoxObstacle, PositionWeights, action_index
from hyperguider.planning import world as world_mod
from hyperguider.planning.learning import learn
from hyperguider.planning.local_planner import RobotState
from hyperguider.pose import Pose
from hyperguider.robot import package_share_dir


@pytest.fixture(scope="module")
def stairs():
    with Session("stairs10", autoplan=False) as s:
        yield s


@pytest.fixture
def position_only(monkeypatch):
    """The box-on-the-5th-tread tests are about learning, so the global path must walk into
    the box: the heading-aware search (on by default since issue 21) routes the body around
    it and the first request reaches the goal, learning nothing."""
    monkeypatch.setattr(world_mod, "HEADING_AWARE", False)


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


def validate(session, states, boxes=()):
    mesh = session.world.mesh
    v = PathValidator(
        str(session.robot.urdf_path), [str(package_share_dir())], mesh.vertices, mesh.faces, boxes
    )
    docs, names = states_document(session.robot, states)
    return v.check(docs, names)


def test_trunk_follows_the_stair_slope_and_stands_level_on_flat_ground(stairs):
    lp = _planner(stairs)
    # Mid-staircase: rise 0.10 over tread 0.30 is an 18.4° slope; pinocchio pitch < 0 is nose up.
    z, R = lp.terrain.trunk_pose(np.array([1.5, 0.0]), 0.8, 0.0)
    roll, pitch, yaw = pin.rpy.matrixToRpy(R)
    assert -pitch == pytest.approx(math.atan(0.1 / 0.3), abs=math.radians(4))
    assert abs(roll) < 1e-6 and abs(yaw) < 1e-9
    z, R = lp.terrain.trunk_pose(np.array([-1.0, 0.0]), 0.3, 0.0)
    assert np.allclose(R, np.eye(3)) and z == pytest.approx(stairs.robot.standing_height)


def test_start_state_stands_on_the_ground(stairs):
    lp = _planner(stairs)
    s0 = lp.initial_state(stairs.state.start)
    assert s0.on_surface.all() and s0.swing == -1
    assert s0.as_vector().shape == (18,)
    # Feet on the ground (the foot frame sits sole_offset above it), under the hips.
    assert np.allclose(s0.feet[:, 2], stairs.robot.sole_offset, atol=1e-6)
    valid, d, why = lp.validate(s0)
    assert valid is not None and why == "" and not d.any()


def test_validity_rules_name_the_failure_and_push_the_right_way(stairs):
    lp = _planner(stairs)
    s0 = lp.initial_state(stairs.state.start)
    # Trunk lifted far above the feet: the legs overstretch, d pulls the trunk down.
    high = RobotState(s0.position + [0, 0, 0.3], s0.rotation, s0.joints, s0.feet, s0.on_surface, -1)
    valid, d, why = lp.validate(high)
    assert valid is None and why == "reach"
    assert d[2] < 0 and abs(d[2]) > 3 * np.hypot(d[0], d[1])
    # The gain scales with the voxel size.
    assert np.linalg.norm(d) == pytest.approx(stairs.params.repulsion_gain * 0.05)
    # Feet far behind the hips: d moves the trunk back toward them.
    behind = s0.feet - [0.45, 0, 0]
    valid, d, why = lp.validate(
        RobotState(s0.position, s0.rotation, s0.joints, behind, s0.on_surface, -1)
    )
    assert valid is None and why in ("hip", "reach") and d[0] < 0
    # Two feet off any surface: invalid for support.
    off = s0.on_surface.copy()
    off[:2] = False
    valid, d, why = lp.validate(RobotState(s0.position, s0.rotation, s0.joints, s0.feet, off, -1))
    assert valid is None and why == "support" and d[2] < 0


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


def test_a_foot_never_stands_inside_a_virtual_obstacle():
    with Session("stairs10", autoplan=False) as s:
        lp = s.world.local_planner(s.params)
        s0 = lp.initial_state(s.state.start)
        foot = s0.feet[0]
        # A flat box around the front-left foot only: the foot's own contact element is in it.
        s.world.sync_obstacles({1: BoxObstacle((foot[0], foot[1], 0.02), (0.06, 0.06, 0.04), 0.0)})
        lp = s.world.local_planner(s.params)
        valid, _, why = lp.validate(s0)
        assert valid is None and why == "collision"


def test_shank_on_the_foot_link_is_checked_not_only_the_foot():
    """ANYmal C hangs its lower shank cylinder on the foot link: it must be collision-checked,
    and only contacts inside the foot's contact ball are the foot standing."""
    with Session("stairs10", "anymal_c", autoplan=False) as s:
        robot = s.robot
        names = [robot.geometry.geometryObjects[g].name for g in range(robot.geometry.ngeoms)]
        shank = [
            g
            for g, n in enumerate(names)
            if robot.geometry_links[g] == "LF_FOOT" and not robot.geometry_is_foot[g]
        ]
        assert shank, names
        lp = s.world.local_planner(s.params)
        s0 = lp.initial_state(s.state.start)
        valid, _, _ = lp.validate(s0)
        assert valid is not None  # standing: the shank's contacts near the foot are forgiven
        # A thin slab through the middle of that shank cylinder, well clear of the foot.
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = s0.rotation, s0.position
        pin.forwardKinematics(robot.model, lp.ws.data, robot.configuration(T, s0.joints))
        go = robot.geometry.geometryObjects[shank[0]]
        p = (lp.ws.data.oMi[go.parentJoint] * go.placement).translation
        assert p[2] - s0.feet[0, 2] > 0.1
        s.world.sync_obstacles({1: BoxObstacle(tuple(p), (0.02, 0.3, 0.02), 0.0)})
        lp = s.world.local_planner(s.params)
        q = robot.configuration(T, s0.joints)
        assert "LF_FOOT" in {c.link for c in lp.ws.collide(s.world.collision, q)}
        # The checker either rejects the state or, since ANYmal's knee limits allow it, takes
        # the other knee branch, which clears the slab.
        v = lp.check(s0)
        if v.valid:
            assert np.sign(v.joints[2]) != np.sign(s0.joints[0, 2])
            assert not lp.ws.collide(s.world.collision, robot.configuration(T, v.joints))
        else:
            assert v.reason == "collision"


def test_swing_is_checked_along_its_arc(stairs):
    lp = _planner(stairs)
    s0 = lp.initial_state(stairs.state.start)
    lift = s0.feet[0].copy()
    land = lift + [0.12, 0.0, 0.0]
    path, apex = lp.terrain.swing_arc(lift, land, 0.04, stairs.robot.sole_offset, 5)
    assert apex[2] == pytest.approx(lift[2] + 0.04)
    assert np.all(path[:, 2] > lift[2]) and np.all(np.diff(path[:, 0]) >= 0)
    feet = s0.feet.copy()
    feet[0] = apex
    on = np.array([False, True, True, True])
    cand = RobotState(s0.position, s0.rotation, s0.joints, feet, on, 0, land, True)
    assert lp.check(cand, path).valid
    # A thin bar right above the lift-off point, under the apex: the state (the foot at its
    # apex over the middle of the step) is clear of it, the foot's way up is not.
    bar = BoxObstacle((lift[0], lift[1], lift[2] + 0.03), (0.01, 0.2, 0.01), 0.0)
    w = stairs.world
    w.sync_obstacles({1: bar})
    try:
        lp2 = w.local_planner(stairs.params)
        assert lp2.check(cand).valid  # the state itself is clear ...
        v = lp2.check(cand, path)
        assert v.reason == "swing" and v.legs == (0,)  # ... its swing is not
    finally:
        w.sync_obstacles({})


def test_propagation_clamps_translation_and_rotation(stairs):
    lp = _planner(stairs)
    prm = stairs.params
    s0 = lp.initial_state(stairs.state.start)
    target = s0.position + [1.0, 0.5, 0.0]
    frame = pin.rpy.rpyToMatrix(0.0, -0.4, 0.5)
    cand, acc, path, dp, dr = lp.propagate(s0, target, frame, np.zeros(4))
    assert np.linalg.norm(cand.position - s0.position) == pytest.approx(prm.step_max)
    angle = np.linalg.norm(pin.log3(s0.rotation.T @ cand.rotation))
    assert angle <= prm.rot_max + 1e-9
    # The gait lifts exactly one leg, the others keep their world positions, and the lifted
    # one shows at its swing apex with a touch-down planned.
    assert 0 <= cand.swing < 4 and path is not None and cand.touchdown is not None
    still = [k for k in range(4) if k != cand.swing]
    assert np.allclose(cand.feet[still], s0.feet[still])
    assert cand.feet[cand.swing, 2] > s0.feet[cand.swing, 2]


def test_local_path_is_sound_for_an_independent_validator(stairs):
    lp = _planner(stairs)
    pos, act = PositionWeights(), ActionWeights()
    res = _run(stairs, lp, pos, act)
    assert res.reached_goal, res.partial_reason
    prm = stairs.params
    for a, b in zip(res.states, res.states[1:], strict=False):
        assert np.linalg.norm(b.position - a.position) <= prm.step_max + 1e-9
        assert b.on_surface.sum() >= 3
    assert np.linalg.norm(res.states[-1].position[:2] - stairs.state.goal.xyz[:2]) < prm.step_max
    report = validate(stairs, res.states)
    assert not report.failures and report.min_support >= 3
    assert report.worst_penetration <= 0.005


@pytest.mark.usefixtures("position_only")
def test_invalidations_raise_the_weights_they_name():
    with Session("stairs10", autoplan=False) as s:
        s.add_obstacle(center=(1.35, 0.0, 0.6), size=(0.2, 0.2, 0.2))
        s.world.sync_obstacles(s.state.obstacle_map)
        lp = _planner(s)
        pos, act = PositionWeights(), ActionWeights()
        res = _run(s, lp, pos, act)
        assert res.requests == 1 + len(res.invalidations) >= 2
        for inv in res.invalidations:
            assert pos.get(inv.cell) > 0
            if inv.previous != inv.cell:
                key = (inv.previous, action_index(np.subtract(inv.cell, inv.previous)))
                assert act.get(key) > 0
        # Contacts weight the cells around them, not only g_i.
        assert any(inv.spread > 0 for inv in res.invalidations if inv.reason == "collision")
        assert len(pos) > len({inv.cell for inv in res.invalidations})
        # The whole global path the local path followed, not just the last replan's piece:
        # from the start cell to the goal cell, one neighbour move at a time.
        f = res.followed
        cells = f.cells
        assert len(f.pieces) >= 2 and f.requests[-1] == res.requests
        assert np.array_equal(f.pieces[-1], res.global_plan.cells)
        assert len(cells) > len(res.global_plan.cells)
        assert tuple(cells[0]) == tuple(s.world.snap(s.state.start, "start"))
        assert tuple(cells[-1]) == tuple(s.world.snap(s.state.goal, "goal"))
        assert np.abs(np.diff(cells, axis=0)).max() == 1
        assert list(f.requests) == sorted(set(f.requests))
        assert len(f.replans) == len(f.pieces) - 1


@pytest.mark.usefixtures("position_only")
def test_learning_loop_converges_and_weights_only_grow():
    with Session("stairs10", autoplan=False) as s:
        s.add_obstacle(center=(1.35, 0.0, 0.6), size=(0.2, 0.2, 0.2))
        s.world.sync_obstacles(s.state.obstacle_map)
        lp = _planner(s)
        pos, act = PositionWeights(), ActionWeights()
        result = learn(lambda: _run(s, lp, pos, act), pos, act, max_iterations=10)
        its = result.iterations
        assert result.converged and all(it.reached_goal for it in its)
        req = [it.requests for it in its]
        # Iteration 1 makes the most requests; they fall to the minimum (the first plan only).
        assert req[0] == max(req) > 1 and req[-1] == 1
        # The last iteration learned nothing, so a further one repeats it exactly.
        again = _run(s, lp, pos, act)
        assert again.requests == 1 and len(again.states) == its[-1].path_states
        counts = [it.position_weights for it in its]
        assert counts == sorted(counts) and counts[0] > 0


@pytest.mark.usefixtures("position_only")
def test_paper_rules_learn_one_cell_per_failure():
    params = LocalPlannerParams(paper_rules=True, time_budget_s=10)
    with Session("stairs10", autoplan=False, params=params) as s:
        s.add_obstacle(center=(1.35, 0.0, 0.6), size=(0.2, 0.2, 0.2))
        s.world.sync_obstacles(s.state.obstacle_map)
        lp = _planner(s)
        pos, act = PositionWeights(), ActionWeights()
        res = _run(s, lp, pos, act)
        assert res.requests > 1
        assert all(inv.spread == 0 for inv in res.invalidations)
        assert len(pos) == len({inv.cell for inv in res.invalidations})


def test_a_goal_the_robot_cannot_stand_at_is_named():
    with Session("stairs10", autoplan=False) as s:
        # A box against the robot's rear legs when it stands at the goal.
        s.add_obstacle(center=(3.2, 0.0, 1.15), size=(0.3, 0.3, 0.3))
        result = s.learn(1)
        it = result.iterations[0]
        assert not it.reached_goal
        assert "cannot stand at the goal" in it.partial_reason


def test_start_the_robot_cannot_stand_on_is_reported(stairs):
    lp = _planner(stairs)
    with pytest.raises(InvalidPoseError):
        lp.initial_state(Pose((-1.6, 0.0, 0.28), 0.0))  # the rear feet past the ground's edge


def test_iteration_budget_returns_the_partial_path_reported_as_partial():
    # A count budget (40 propagated states, far fewer than stairs10's path needs): the same
    # verdict on any machine, where a wall-clock budget passes on a slow one only.
    params = LocalPlannerParams(max_states=40, time_budget_s=None)
    with Session("stairs10", autoplan=False, params=params) as s:
        result = s.learn(1)
        it = result.iterations[0]
        assert not it.reached_goal
        assert "max_states" in it.partial_reason and it.stop_reason == "max_states"
        # The best path so far is kept and shown, and the session says it is partial.
        assert 1 < it.path_states == len(s.snapshot().result.states)
        snap = s.snapshot()
        assert snap.status == "error" and "goal not reached" in snap.detail


def test_turning_on_the_spot_is_a_one_cell_plan_that_reaches_the_goal_yaw():
    with Session("stairs10", autoplan=False) as s:
        p = s.state.start.xyz
        s.set_goal((p[0] + 0.01, p[1], p[2]), math.radians(90))
        result = s.learn(3)
        assert result.converged and result.iterations[-1].requests == 1
        last = s.snapshot().result.states[-1]
        assert last.rpy[2] == pytest.approx(math.radians(90), abs=s.params.rot_max)
        assert len(s.snapshot().result.global_plan.cells) == 1


def test_the_time_budget_grows_with_the_first_global_paths_length(monkeypatch):
    from hyperguider.planning import problem
    from hyperguider.planning.problem import TerminationCondition

    term = TerminationCondition(time_budget_s=20.0)
    term.scale_budget(117.0, 10.0)
    assert term.time_budget_s == pytest.approx(234.0)
    term = TerminationCondition(time_budget_s=20.0)
    term.scale_budget(3.0, 10.0)  # a room's path keeps the plain budget
    assert term.time_budget_s == 20.0
    term.scale_budget(500.0, None)
    assert term.time_budget_s == 20.0
    # In the planner, on a clock that moves one second per reading (so no machine is fast
    # enough to beat it): a 0.01 s budget stops stairs10's ~4.8 m path at the first check,
    # unless it is meant for a path of 0.1 um and so scales to ~5 days.
    monkeypatch.setattr(problem, "time", _TickingClock(step_s=1.0))
    with Session("stairs10", autoplan=False) as s:
        tight = dataclasses.replace(s.params, time_budget_s=0.01, time_budget_ref_m=None)
        res = _run(s, s.world.local_planner(tight), PositionWeights(), ActionWeights())
        assert not res.reached_goal and "time budget" in res.partial_reason
        assert res.stop_reason == "time_budget" and "wall-clock guard" in res.partial_reason
        scaled = dataclasses.replace(tight, time_budget_ref_m=1e-7)
        res = _run(s, s.world.local_planner(scaled), PositionWeights(), ActionWeights())
        assert res.reached_goal, res.partial_reason


class _TickingClock:
    """A stand-in for the `time` module whose perf_counter advances `step_s` per call."""

    def __init__(self, step_s: float) -> None:
        self.now, self.step_s = time.perf_counter(), step_s

    def perf_counter(self) -> float:
        self.now += self.step_s
        return self.now
