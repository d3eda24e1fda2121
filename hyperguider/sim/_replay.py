"""The physics replay: the robot starts standing at the plan's first state, its 12 joint
servos track the timed joint trajectory (linear between states, as a JointTrajectory
controller does, with the segment's velocity as feed-forward), torques clipped to the URDF's
effort limits, and nothing else acts on it: no forces on the trunk, no resets. What the trunk
and the feet do is measured against the plan."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..errors import SimulationError
from ._clearance import planned_clearance
from ._model import SimModel, build_model, require_mujoco
from ._reference import build_reference
from ._video import VIDEO_FPS, Video

GOAL_TOLERANCE_M = 0.15
"""`reached`: the trunk ends this close to the goal."""
FALL_TILT_DEG = 30.0
"""`fell`: the trunk's up axis leaves the plan's by more than this."""
SETTLE_S = 0.5
"""The robot holds the last state this long before the trunk's end position is taken."""
TIME_SCALE = 2.0
"""The replay's default stretch of the time law's times (see docs/simulate.md)."""
START_S = 0.5
"""The robot stands at the first state this long before the plan's clock starts: it is put
there a few millimetres off the ground (the servos sag under the weight) and settles first."""
CHECK_EVERY = 10
"""Physics steps between checks of tilt, contacts and feet (10 ms)."""


@dataclass(frozen=True)
class SimReport:
    """What one replay showed (`to_dict` gives the JSON document's keys)."""

    reached: bool
    """The trunk ended within GOAL_TOLERANCE_M of the goal."""
    fell: bool
    """Tilt off the plan beyond FALL_TILT_DEG, or a non-foot body touched the scene."""
    goal_error_m: float
    max_tilt_error_deg: float
    max_foot_slip_m: float
    """Largest horizontal drift of a foot while it kept touching the scene."""
    sim_time_s: float
    """Simulated seconds (the replay stops at a fall)."""
    wall_time_s: float
    simulator: dict
    """{name, version}."""
    fall_reason: str | None = None
    fell_at_s: float | None = None
    plan_time_s: float = 0.0
    """Length of the timed trajectory (after `time_scale`; the start settle not included)."""
    time_scale: float = 1.0
    """The plan's times were stretched by this."""
    trunk_trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    """(N, 3) simulated trunk positions, one per check."""
    tilt_trace: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(N,) tilt off the plan (degrees) at each check: where a fall builds up."""
    contact_trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 4), dtype=bool))
    """(N, 4) which feet touched the scene at each check."""
    yaw_trace: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """(N,) heading off the plan (degrees, signed) at each check: an open-loop walk drifts."""
    feet_trace: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 3)))
    """(N, 4, 3) the simulated foot points at each check."""
    notes: tuple[str, ...] = ()
    """One line each: what could not be done (no video renderer) or how the scene went in."""

    def to_dict(self) -> dict:
        return {
            "simulator": self.simulator,
            "reached": self.reached,
            "fell": self.fell,
            "fall_reason": self.fall_reason,
            "fell_at_s": self.fell_at_s,
            "goal_error_m": self.goal_error_m,
            "max_tilt_error_deg": self.max_tilt_error_deg,
            "max_foot_slip_m": self.max_foot_slip_m,
            "sim_time_s": self.sim_time_s,
            "plan_time_s": self.plan_time_s,
            "time_scale": self.time_scale,
            "wall_time_s": self.wall_time_s,
            "notes": list(self.notes),
            "trunk_trace": self.trunk_trace.round(4).tolist(),
        }


def _check_trajectory(states, times) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(times, dtype=float).reshape(-1)
    if len(states) < 1 or len(t) != len(states):
        raise SimulationError(f"need one time per state, got {len(t)} for {len(states)} states")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise SimulationError("the states' times must be finite and strictly increasing")
    q = np.array([np.asarray(s.joints, dtype=float).reshape(12) for s in states])
    return t - t[0], q


def simulate(
    robot,
    scene,
    states,
    times,
    *,
    goal: np.ndarray | None = None,
    obstacles=(),
    pitch: float | None = None,
    max_sim_s: float | None = None,
    settle_s: float = SETTLE_S,
    start_s: float = START_S,
    time_scale: float = TIME_SCALE,
    motion: bool = True,
    video: str | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimReport:
    """Replay `states` at `times` (seconds) in MuJoCo and measure it against the plan.
    `goal` defaults to the last state's trunk position; `max_sim_s` stops early (tests);
    `start_s` the robot stands at the first state before the plan's clock starts;
    `time_scale` stretches the plan's times (2: half the pace); `motion` tracks the planner's
    checked motion between states (`_reference`), False the joint-linear trajectory;
    `progress(fraction)` is called about every 0.1 simulated seconds."""
    mujoco = require_mujoco()
    if not (math.isfinite(time_scale) and 0.1 <= time_scale <= 100):
        raise SimulationError(f"time scale must be between 0.1 and 100, got {time_scale}")
    if not (math.isfinite(start_s) and 0 <= start_s <= 60):
        raise SimulationError(f"start settle must be between 0 and 60 s, got {start_s}")
    t_plan, q_plan = _check_trajectory(states, times)
    t_plan = t_plan * float(time_scale) + float(start_s)
    ref = build_reference(robot, states, t_plan - t_plan[0], motion=motion)
    t_ref, q_ref_all = ref.t + t_plan[0], ref.q
    t_plan = ref.state_t + t_plan[0]  # when the reference reaches each state
    sm: SimModel = build_model(robot, scene, pitch=pitch, obstacles=obstacles)
    m = sm.model
    d = mujoco.MjData(m)
    first = states[0]
    d.qpos[:3] = first.position
    x, y, z, w = Rotation.from_matrix(first.rotation).as_quat()
    d.qpos[3:7] = [w, x, y, z]
    d.qpos[sm.joint_qpos] = q_plan[0]
    mujoco.mj_forward(m, d)
    kp, kv = sm.gains
    distinct = np.concatenate([[True], np.diff(t_plan) > 1e-9])
    slerp = (
        Slerp(t_plan[distinct], Rotation.from_matrix([s.rotation for s in states])[distinct])
        if distinct.sum() > 1
        else None
    )
    plan_R0 = np.asarray(first.rotation, dtype=float)
    goal_p = np.asarray(states[-1].position if goal is None else goal, dtype=float)
    end = t_plan[-1] + float(settle_s)
    if max_sim_s is not None:
        end = min(end, float(max_sim_s))
    n_steps = int(math.ceil(end / m.opt.timestep))
    dq = (
        np.diff(q_ref_all, axis=0) / np.diff(t_ref)[:, None]
        if len(t_ref) > 1
        else np.zeros((0, 12))
    )
    cam = Video(mujoco, m, video) if video else None
    next_frame = 0.0

    max_tilt, max_slip = 0.0, 0.0
    anchor: list[np.ndarray | None] = [None] * 4
    fell_reason, fell_at = None, None
    trace, tilts, yaws, feet_down, feet_at = [], [], [], [], []
    next_progress = 0.0
    t0 = time.perf_counter()
    for step in range(n_steps):
        t = d.time
        k = int(np.searchsorted(t_ref, t, side="right")) - 1
        if k < 0:
            q_ref, v_ref = q_ref_all[0], np.zeros(12)
        elif k >= len(t_ref) - 1:
            q_ref, v_ref = q_ref_all[-1], np.zeros(12)
        else:
            a = (t - t_ref[k]) / (t_ref[k + 1] - t_ref[k])
            q_ref, v_ref = q_ref_all[k] + a * (q_ref_all[k + 1] - q_ref_all[k]), dq[k]
        d.ctrl[:] = q_ref + (kv / kp) * v_ref  # kp(q_ref - q) + kv(v_ref - v)
        mujoco.mj_step(m, d)
        if cam is not None and d.time >= next_frame:
            cam.grab(d, sm.trunk_body)
            next_frame += 1.0 / VIDEO_FPS
        if step % CHECK_EVERY:
            continue
        trace.append(d.xpos[sm.trunk_body].copy())
        up_sim = d.xmat[sm.trunk_body].reshape(3, 3)[:, 2]
        tc = min(max(d.time, t_plan[0]), t_plan[-1])
        plan_R = slerp([tc]).as_matrix()[0] if slerp else plan_R0
        tilt = math.degrees(math.acos(float(np.clip(up_sim @ plan_R[:, 2], -1.0, 1.0))))
        max_tilt = max(max_tilt, tilt)
        touching, bad = _contacts(m, d, sm)
        tilts.append(tilt)
        x_sim, x_plan = d.xmat[sm.trunk_body].reshape(3, 3)[:, 0], plan_R[:, 0]
        yaws.append(math.degrees(math.atan2(x_sim[1], x_sim[0]) - math.atan2(x_plan[1], x_plan[0])))
        feet_down.append(touching)
        feet_at.append(d.site_xpos[sm.foot_sites].copy())
        for leg in range(4):
            foot = d.site_xpos[sm.foot_sites[leg]][:2].copy()
            if not touching[leg]:
                anchor[leg] = None
            elif anchor[leg] is None:
                anchor[leg] = foot
            else:
                max_slip = max(max_slip, float(np.linalg.norm(foot - anchor[leg])))
        if tilt > FALL_TILT_DEG:
            fell_reason = f"trunk tilted {tilt:.0f}° off the plan"
        elif bad is not None:
            k = int(np.searchsorted(t_plan, d.time, side="right")) - 1
            shape = sm.shape_names.index(bad)
            near = [states[j] for j in (k, k + 1) if 0 <= j < len(states)]
            gap = min(planned_clearance(mujoco, sm, s, shape) for s in near)
            fell_reason = (
                f"{bad} touched the scene (the plan keeps it {gap * 1000:.1f} mm from the"
                f" scene at states {k}–{k + 1})"
            )
        if fell_reason is not None:
            fell_at = float(d.time)
            break
        if progress is not None and d.time >= next_progress:
            progress(min(d.time / end, 1.0))
            next_progress += 0.1
    wall = time.perf_counter() - t0
    notes = [f"scene {k}: {v}" for k, v in sm.scene_parts.items()]
    if ref.linear_intervals:
        notes.append(f"{ref.linear_intervals} intervals joint-linear (IK failed along the motion)")
    if cam is not None:
        note = cam.close()
        if note:
            notes.append(note)
    if progress is not None:
        progress(1.0)
    trunk_end = d.xpos[sm.trunk_body].copy()
    err = float(np.linalg.norm(trunk_end - goal_p))
    return SimReport(
        reached=err <= GOAL_TOLERANCE_M,
        fell=fell_reason is not None,
        goal_error_m=round(err, 4),
        max_tilt_error_deg=round(max_tilt, 2),
        max_foot_slip_m=round(max_slip, 4),
        sim_time_s=round(float(d.time), 3),
        wall_time_s=round(wall, 3),
        simulator={"name": "mujoco", "version": mujoco.__version__},
        fall_reason=fell_reason,
        fell_at_s=fell_at,
        plan_time_s=round(float(t_plan[-1] - t_plan[0]), 3),
        time_scale=float(time_scale),
        trunk_trace=np.array(trace).reshape(-1, 3),
        tilt_trace=np.array(tilts, dtype=float),
        yaw_trace=(np.array(yaws, dtype=float) + 180.0) % 360.0 - 180.0,
        contact_trace=np.array(feet_down, dtype=bool).reshape(-1, 4),
        feet_trace=np.array(feet_at, dtype=float).reshape(-1, 4, 3),
        notes=tuple(notes),
    )


def _contacts(m, d, sm: SimModel) -> tuple[np.ndarray, str | None]:
    """(which feet touch the scene, the name of a non-foot shape touching it or None). A
    last-link shape's contact inside its foot's contact ball is the foot, as in the planner."""
    touching = np.zeros(4, dtype=bool)
    bad = None
    for c in d.contact[: d.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        g = g1 if sm.geom_shape[g1] >= 0 else g2
        shape = int(sm.geom_shape[g])
        if shape < 0:
            continue
        leg = int(sm.robot_leg[shape])
        if sm.robot_is_foot[shape]:
            touching[leg] = True
            continue
        if leg >= 0 and sm.robot_last_link[shape]:
            ball = d.site_xpos[sm.ball_sites[leg]]
            if np.linalg.norm(np.asarray(c.pos) - ball) <= sm.ball_radius[leg]:
                touching[leg] = True
                continue
        if bad is None:
            bad = sm.shape_names[shape]
    return touching, bad


def simulate_plan(plan, *, speed: float | None = None, **kwargs) -> SimReport:
    """Replay an export's plan (`PlanExport`) timed by the time law at `speed` (the trunk's
    bound, default the exports'), its virtual boxes in the scene; see `simulate`."""
    from ..export import DEFAULT_SPEED, time_axis

    times = time_axis(plan.robot, plan.states, DEFAULT_SPEED if speed is None else speed)
    boxes = [(b.center, b.size, b.yaw) for _, b in plan.obstacles]
    return simulate(
        plan.robot,
        plan.scene,
        plan.states,
        times,
        goal=np.asarray(plan.goal.position),
        obstacles=boxes,
        **kwargs,
    )


def simulate_document(doc, scene, robot, **kwargs) -> SimReport:
    """Replay a read `hyperguider-path` document (`PathDocument`) for `robot` in `scene`: at
    its own times when they increase strictly, else timed by the time law at its speed."""
    from ..planning.timing import DEFAULT_SPEED, GaitTiming, state_times

    header = doc.header
    if header.get("robot") not in (None, robot.name):
        raise SimulationError(f"the path was planned for {header['robot']!r}, not {robot.name!r}")
    names = [list(leg.joint_names) for leg in robot.legs]
    if header.get("joint_names") not in (None, names):
        raise SimulationError(f"the path's joint names are not {robot.name}'s: {names}")
    times = np.asarray(doc.times, dtype=float)
    if not (np.all(np.isfinite(times)) and np.all(np.diff(times) > 0)):
        speed = float(header.get("speed", DEFAULT_SPEED))
        times = state_times(robot, doc.states, GaitTiming(max_speed=speed))
    boxes = [
        (o["center"], o["size"], float(o.get("yaw", 0.0))) for o in header.get("obstacles", [])
    ]
    goal = header.get("goal", {}).get("position")
    return simulate(
        robot,
        scene,
        doc.states,
        times,
        goal=None if goal is None else np.asarray(goal),
        obstacles=boxes,
        **kwargs,
    )
