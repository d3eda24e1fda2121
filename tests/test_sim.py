"""The MuJoCo replay (hyperguider.sim): the model is the planner's robot in the scene, a robot
standing still stays up, a tipped plan is reported as a fall, a path document replays through
the CLI with every report key, and a missing `mujoco` is one line naming the extra. Every
replay here is a few hundred physics steps."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("mujoco")

from hyperguider.cli import main  # noqa: E402
from hyperguider.errors import SimulationError  # noqa: E402
from hyperguider.export import PlanExport, write_path_document  # noqa: E402
from hyperguider.planning.local_types import RobotState  # noqa: E402
from hyperguider.pose import Pose  # noqa: E402
from hyperguider.robot import load_robot  # noqa: E402
from hyperguider.scene import load_scene  # noqa: E402
from hyperguider.sim import build_model, require_mujoco, simulate  # noqa: E402

REPORT_KEYS = {
    "simulator",
    "reached",
    "fell",
    "goal_error_m",
    "max_tilt_error_deg",
    "max_foot_slip_m",
    "sim_time_s",
    "wall_time_s",
}


@pytest.fixture(scope="module")
def stairs():
    return load_scene("stairs10")


def _standing(robot, x: float = -1.0, rotation=None) -> RobotState:
    """The robot's nominal stance on stairs10's ground (top at z = 0)."""
    joints = np.asarray(robot.nominal_joints, dtype=float).reshape(4, 3)
    feet = robot.feet_in_trunk(joints) + [x, 0.0, robot.standing_height]
    return RobotState(
        position=np.array([x, 0.0, robot.standing_height]),
        rotation=np.eye(3) if rotation is None else rotation,
        joints=joints,
        feet=feet,
        on_surface=np.ones(4, dtype=bool),
        swing=-1,
    )


@pytest.mark.parametrize("name", ["go1", "solo12"])
def test_the_model_is_the_planners_robot_in_the_scene(name, stairs):
    mujoco = require_mujoco()
    robot = load_robot(name)
    sm = build_model(robot, stairs)
    m = sm.model
    assert m.nu == 12 and m.nq == robot.model.nq
    pin_mass = sum(float(i.mass) for i in robot.model.inertias)
    assert float(m.body_mass.sum()) == pytest.approx(pin_mass, rel=1e-3)
    assert int((sm.geom_shape >= 0).sum()) == len(robot.geometry.geometryObjects)
    # servos clipped to the URDF's efforts, in the planner's joint order
    effort = [robot.model.effortLimit[v] for leg in robot.legs for v in leg.v_index]
    np.testing.assert_allclose(m.actuator_forcerange[:, 1], effort)
    # the staircase is split into boxes whose tops are the treads (not one convex hull)
    scene = sm.geom_shape < 0
    boxes = scene & (m.geom_type == mujoco.mjtGeom.mjGEOM_BOX)
    tops = np.round(m.geom_pos[boxes, 2] + m.geom_size[boxes, 2], 4)
    assert set(np.round(np.arange(1, 11) * 0.1, 4)) <= set(tops.tolist())
    assert m.geom_friction[scene, 0] == pytest.approx(0.8)


@pytest.mark.parametrize("name", ["go1", "solo12", "anymal_c"])
def test_the_models_kinematics_are_pinocchios(name, stairs):
    """Joint order, axes and placements: MuJoCo's feet are where the planner's FK puts them."""
    import pinocchio as pin

    mujoco = require_mujoco()
    robot = load_robot(name)
    sm = build_model(robot, stairs)
    d = mujoco.MjData(sm.model)
    rng = np.random.default_rng(1)
    for _ in range(3):
        joints = np.asarray(robot.nominal_joints).reshape(12) + rng.normal(0.0, 0.4, 12)
        T = np.eye(4)
        T[:3, :3] = pin.rpy.rpyToMatrix(*rng.normal(0.0, 0.3, 3))
        T[:3, 3] = rng.normal(0.0, 1.0, 3)
        q = robot.configuration(T, joints)
        d.qpos[:7] = q[[0, 1, 2, 6, 3, 4, 5]]  # pinocchio's xyz + quat xyzw → MuJoCo's wxyz
        d.qpos[sm.joint_qpos] = joints
        mujoco.mj_kinematics(sm.model, d)
        want = robot.feet_in_trunk(joints) @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(d.site_xpos[sm.foot_sites], want, atol=1e-9)


@pytest.mark.parametrize("name", ["go1", "solo12"])
def test_a_robot_standing_still_at_its_first_state_does_not_fall(name, stairs):
    robot = load_robot(name)
    state = _standing(robot)
    rep = simulate(robot, stairs, [state, state], [0.0, 0.05], max_sim_s=0.3)
    assert not rep.fell, rep.fall_reason
    assert rep.reached and rep.goal_error_m < 0.03
    assert rep.max_tilt_error_deg < 3.0 and rep.max_foot_slip_m < 0.01
    assert rep.sim_time_s == pytest.approx(0.3, abs=0.002)
    assert len(rep.trunk_trace) >= 25


def test_feet_held_by_friction_do_not_creep(stairs):
    """MuJoCo's contacts are soft: under the stance's internal forces a standing foot creeps
    (go1 slid back 16 cm in 10 s with MuJoCo's default cone, 7 mm with the elliptic one).
    With the noslip solver nothing moves once the robot has settled."""
    robot = load_robot("go1")
    s = _standing(robot)
    rep = simulate(robot, stairs, [s, s], [0.0, 2.0])  # 0.5 s + 4 s + 0.5 s
    settled = int(1.0 / 0.01)
    drift = np.linalg.norm(rep.feet_trace[-1, :, :2] - rep.feet_trace[settled, :, :2], axis=1)
    assert drift.max() < 5e-4, drift


def test_a_body_shift_on_four_feet_moves_the_trunk_as_planned(stairs):
    """The servos, the feet's friction and the trunk's freedom together: a trunk shift the
    legs can do (IK with the feet kept) is done, feet planted."""
    robot = load_robot("go1")
    ws = robot.workspace()
    start = _standing(robot)
    T = np.eye(4)
    T[:3, 3] = start.position + [0.03, 0.01, -0.01]
    q, ok = ws.full_ik(T, start.feet, start.joints.reshape(12))
    assert ok.all()
    moved = RobotState(T[:3, 3], np.eye(3), q.reshape(4, 3), start.feet, start.on_surface, -1)
    rep = simulate(robot, stairs, [start, moved], [0.0, 0.3])  # 0.5 s start, 0.6 s, 0.5 s hold
    assert not rep.fell and rep.goal_error_m < 0.01
    assert rep.max_foot_slip_m < 0.005 and rep.max_tilt_error_deg < 2.0


def test_a_plan_the_trunk_cannot_follow_is_a_fall(stairs):
    robot = load_robot("go1")
    tipped = _standing(robot, rotation=Rotation.from_euler("x", 50, degrees=True).as_matrix())
    rep = simulate(robot, stairs, [_standing(robot), tipped], [0.0, 0.1], max_sim_s=0.3, start_s=0)
    assert rep.fell and "tilted" in rep.fall_reason
    assert rep.max_tilt_error_deg > 30 and rep.fell_at_s <= 0.3


def test_a_far_goal_is_not_reached(stairs):
    robot = load_robot("go1")
    s = _standing(robot)
    rep = simulate(robot, stairs, [s, s], [0.0, 0.05], goal=s.position + [1.0, 0, 0], max_sim_s=0.1)
    assert not rep.reached and rep.goal_error_m == pytest.approx(1.0, abs=0.03)


def test_a_path_document_replays_and_the_json_has_every_key(stairs, tmp_path, capsys):
    robot = load_robot("go1")
    a = _standing(robot)
    b = _standing(robot, x=-0.995)
    plan = PlanExport(
        scene=stairs,
        robot=robot,
        states=(a, b),
        global_path=np.zeros((0, 3)),
        start=Pose(tuple(a.position), 0.0),
        goal=Pose(tuple(b.position), 0.0),
    )
    doc = write_path_document(plan, tmp_path / "path.json")
    out = tmp_path / "sim.json"
    rc = main(["simulate", "--scene", "stairs10", "--robot", "go1", "--path", str(doc),
               "--json", str(out)])  # fmt: skip
    assert rc == 0, capsys.readouterr()
    report = json.loads(out.read_text())
    assert REPORT_KEYS <= set(report)
    assert report["simulator"]["name"] == "mujoco" and report["simulator"]["version"]
    assert report["reached"] is True and report["fell"] is False
    # 0.5 s standing at the start, one body shift (the time law's 0.17 s, time scale 2), 0.5 s
    # held at the end, no more
    assert report["sim_time_s"] == pytest.approx(1.0 + report["plan_time_s"], abs=0.01)
    assert report["time_scale"] == 2.0 and report["plan_time_s"] < 0.4
    assert "reached the goal" in capsys.readouterr().out


def test_a_path_for_another_robot_is_refused(stairs, tmp_path, capsys):
    robot = load_robot("go1")
    a = _standing(robot)
    plan = PlanExport(
        stairs, robot, (a, a), np.zeros((0, 3)), Pose((0, 0, 0), 0), Pose((0, 0, 0), 0)
    )
    doc = write_path_document(plan, tmp_path / "path.json")
    assert main(["simulate", "--robot", "solo12", "--path", str(doc)]) == 2
    assert "planned for 'go1'" in capsys.readouterr().err


def test_without_mujoco_the_error_is_one_line_naming_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    with pytest.raises(SimulationError, match=r"hyperguider\[sim\]"):
        require_mujoco()
    assert main(["simulate", "--scene", "stairs10"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pip install 'hyperguider[sim]'" in err


def _crawl(n_states: int):
    """go1's crawl on stairs10's flat ground, `n_states` states from its start (the crawl's
    own propagation and checks: body shifts, swings, touch-downs), and its time law."""
    from hyperguider import LocalPlannerParams, Session
    from hyperguider.planning.timing import state_times

    params = LocalPlannerParams(gait="crawl", time_budget_s=None)
    with Session("stairs10", autoplan=False, params=params) as s:
        lp = s.world.local_planner(s.params)
        state = lp.initial_state(s.state.start)
        target, frame = state.position + [1.0, 0.0, 0.0], state.rotation
        states, acc = [state], np.zeros(4)
        while len(states) < n_states:
            cand, acc, _, _, _ = lp.propagate(states[-1], target, frame, acc)
            nxt, _, why = lp.validate(cand, states[-1])
            assert nxt is not None, why
            states.append(nxt)
        return s.robot, s.scene, states, state_times(s.robot, states)


@pytest.fixture(scope="module")
def crawl():
    return _crawl(26)


def test_a_crawl_plan_walks_in_the_sim_without_falling(crawl):
    """The crawl's states, tracked along the motion the planner checked: the trunk ends where
    the plan does, upright, with the feet planted (no slip beyond a few millimetres)."""
    robot, scene, states, times = crawl
    assert sum(s.swing >= 0 for s in states) >= 4  # four legs swung at least once
    moved = np.linalg.norm(states[-1].position - states[0].position)
    assert moved > 0.08
    rep = simulate(robot, scene, states, times)
    assert not rep.fell, rep.fall_reason
    assert rep.goal_error_m < 0.03 and rep.reached
    assert rep.max_tilt_error_deg < 10.0 and rep.max_foot_slip_m < 0.02
    assert rep.time_scale == 2.0 and rep.plan_time_s == pytest.approx(2 * times[-1], abs=1e-3)
    # the feet do not chatter: a foot makes and breaks contact about once per swing, not
    # dozens of times (servos stiff enough to fight the ground: 58 contact segments here at
    # 0.005 rad of hold error, against 10 for a clean walk; docs/simulate.md)
    swing = np.array([s.swing for s in states])
    lifts = sum(int(((swing[1:] == leg) & (swing[:-1] != leg)).sum()) for leg in range(4))
    c = rep.contact_trace
    segments = int(c[0].sum()) + int((c[1:] & ~c[:-1]).sum())
    assert segments <= 2 * (lifts + 4), (segments, lifts)


def test_a_crawl_tampered_to_stand_on_one_side_falls(crawl):
    """The same plan with the other leg on the swing leg's side lifted too (8 cm straight up
    from its foothold) in every swing state: the robot stands on the two feet of one side,
    the centre of mass far outside them, and tips over."""
    robot, scene, states, times = crawl
    ws = robot.workspace()
    tampered = []
    for s in states:
        if s.swing >= 0:
            other = {0: 2, 2: 0, 1: 3, 3: 1}[s.swing]  # FL-RL, FR-RR
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = s.rotation, s.position
            up = s.feet[other] + [0.0, 0.0, 0.08]
            q3, ok = ws.leg_ik(other, (up - T[:3, 3]) @ T[:3, :3], s.joints[other])
            assert ok
            joints = np.array(s.joints, dtype=float).copy()
            joints[other] = q3
            feet = np.array(s.feet, dtype=float).copy()
            feet[other] = up
            s = RobotState(s.position, s.rotation, joints, feet, s.on_surface, s.swing,
                           s.touchdown, s.touchdown_on)  # fmt: skip
        tampered.append(s)
    rep = simulate(robot, scene, tampered, times)
    assert rep.fell and not rep.reached


def test_the_reference_is_the_motion_the_planner_checked(crawl):
    """Between two states the servos track the planner's motion, not a joint-space line: the
    standing feet stay on their footholds while the trunk moves, a lifting foot rises
    straight up before it travels, and each phase starts and ends at its planned time."""
    from hyperguider.sim._reference import build_reference

    robot, _, states, times = crawl
    ref = build_reference(robot, states, times)
    assert ref.linear_intervals == 0 and len(ref.t) > 5 * len(states)
    lifts = 0
    for k in range(len(states) - 1):
        a, b = states[k], states[k + 1]
        rows = range(ref.state_index[k] + 1, ref.state_index[k + 1] + 1)
        for i in rows:
            world = robot.feet_in_trunk(ref.q[i].reshape(4, 3)) @ ref.trunk[i][:3, :3].T
            world += ref.trunk[i][:3, 3]
            for leg in range(4):
                if a.swing != leg and b.swing != leg:  # standing at both ends
                    np.testing.assert_allclose(world[leg], b.feet[leg], atol=2e-3)
        if b.swing >= 0 and a.swing < 0:  # lift-off: the first samples go straight up
            lifts += 1
            i = ref.state_index[k] + 2
            world = robot.feet_in_trunk(ref.q[i].reshape(4, 3)) @ ref.trunk[i][:3, :3].T
            foot = world[b.swing] + ref.trunk[i][:3, 3]
            assert foot[2] > a.feet[b.swing, 2] + 0.01
            np.testing.assert_allclose(foot[:2], a.feet[b.swing, :2], atol=2e-3)
    assert lifts >= 4
    # a phase's ends keep their planned times (a phase: a run of body shifts, or a swing)
    kind = [(a.swing >= 0) or (b.swing >= 0) for a, b in zip(states[:-1], states[1:], strict=True)]
    ends = [k for k in range(1, len(kind)) if kind[k] != kind[k - 1]]
    assert len(ends) >= 8
    np.testing.assert_allclose(ref.state_t[ends], np.asarray(times)[ends], atol=1e-9)


def test_a_bad_time_scale_is_one_line(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--time-scale", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "time scale must be between 0.1 and 100, got 0" in err[-1]
    with pytest.raises(SimulationError, match="time scale"):
        simulate(load_robot("go1"), load_scene("stairs10"), [], [], time_scale=float("nan"))
