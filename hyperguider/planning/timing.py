"""The time law: when a robot reaches each state of a local path.

The planner's states carry no time. A state lasts as long as its slowest requirement: the trunk
at no more than a maximum speed and turn rate, every joint within its URDF velocity limit
(`model.velocityLimit`, the joints moving linearly between states), and the gait's phases no
shorter than a real leg needs (a swing, a body shift). A quasi-static crawl also rests where
its support changes: each of its phases (a body shift on four feet, or one foot's swing between
four-foot states) moves along one smooth step (3u² − 2u³), whose peak speed is 1.5 and peak
acceleration 6 times its mean (L/T, L/T²). The phase lasts long enough that the trunk's and the
swing leg's inertia move the zero-moment point no more than `zmp_tolerance` from the centre of
mass, and that no joint and no trunk speed goes past its bound at the smooth step's peak.
Exports and the physics replay take their times from here. Format notes: docs/formats.md
("Time axis")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

DEFAULT_SPEED = 0.3
"""Largest trunk speed (m/s) when none is given: a slow walking gait."""
DEFAULT_TURN_RATE = 0.6
"""Largest trunk rotation rate (rad/s) when none is given."""
MIN_STEP_S = 1e-3
"""Every state lasts at least this long, so times increase strictly where nothing moves."""
GRAVITY = 9.81
ZMP_TOLERANCE = 0.01
"""How far (m) inertia may move the zero-moment point in a quasi-static phase: half the
crawl's 2 cm balance margin (`LocalPlannerParams.balance_margin`)."""
PEAK_SPEED = 1.5
"""A smooth step's peak speed over its mean: d/du (3u² − 2u³) at u = 1/2."""
TRUNK_RADIUS_M = 0.5
"""A trunk rotation counts as this arm's way (m per rad) next to the trunk's travel."""
PEAK_ACCEL = 6.0
"""A smooth step's peak acceleration over L/T²: d²/du² (3u² − 2u³) at u = 0 and 1."""


@dataclass(frozen=True)
class GaitTiming:
    """The bounds that time a path. Phase durations of None scale with the robot (Froude):
    a swing takes 2·√(h/g) and a body shift √(h/g), h the nominal standing height."""

    max_speed: float = DEFAULT_SPEED
    """Upper bound on the trunk's speed (m/s): `--speed`."""
    max_turn_rate: float = DEFAULT_TURN_RATE
    """Upper bound on the trunk's rotation rate (rad/s)."""
    swing_s: float | None = None
    """A whole swing, lift-off to touch-down (s). A state shows its swing foot at the apex, so
    each interval where a foot leaves or reaches the ground lasts at least half of it."""
    shift_s: float | None = None
    """A body shift: an interval where the trunk moves with all four feet down (s)."""
    velocity_fraction: float = 1.0
    """Share of each joint's URDF velocity limit the path may use (0 < f ≤ 1)."""
    zmp_tolerance: float = ZMP_TOLERANCE
    """(Quasi-static phases.) Largest shift (m) of the zero-moment point that the trunk's and a
    swing leg's accelerations may cause: a trunk accelerating at a moves it by a·h/g."""
    max_trunk_accel: float | None = None
    """(Quasi-static phases.) The trunk's largest acceleration (m/s²); None: g·zmp_tolerance/h,
    h the standing height (go1: 0.36 m/s²)."""
    max_foot_accel: float | None = None
    """(Quasi-static phases.) A swing foot's largest acceleration (m/s²); None: the whole leg's
    mass moving with the foot, g·zmp_tolerance·M/(m_leg·h) (go1: 13.1 kg, 1.88 kg a leg:
    2.5 m/s²)."""

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_turn_rate"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and 0 < v <= 10):
                raise ValueError(f"{name} must be between 0 and 10, got {v!r}")
        for name in ("swing_s", "shift_s"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0 <= v <= 60):
                raise ValueError(f"{name} must be between 0 and 60 s, got {v!r}")
        if not 0 < self.velocity_fraction <= 1:
            raise ValueError(f"velocity_fraction must be in (0, 1], got {self.velocity_fraction}")
        if not (math.isfinite(self.zmp_tolerance) and 0 < self.zmp_tolerance <= 1):
            raise ValueError(f"zmp_tolerance must be in (0, 1] m, got {self.zmp_tolerance!r}")
        for name in ("max_trunk_accel", "max_foot_accel"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and 0 < v <= 100):
                raise ValueError(f"{name} must be between 0 and 100 m/s², got {v!r}")

    def phases(self, standing_height: float) -> tuple[float, float]:
        """(swing, body shift) durations in seconds for a robot of this standing height."""
        unit = math.sqrt(max(float(standing_height), 0.0) / GRAVITY)
        swing = 2.0 * unit if self.swing_s is None else float(self.swing_s)
        shift = unit if self.shift_s is None else float(self.shift_s)
        return swing, shift

    def accelerations(self, robot) -> tuple[float, float]:
        """(trunk, swing foot) acceleration bounds in m/s² for this robot (see the fields)."""
        h = max(float(robot.standing_height), 1e-3)
        trunk = GRAVITY * self.zmp_tolerance / h
        if self.max_trunk_accel is not None:
            trunk = float(self.max_trunk_accel)
        if self.max_foot_accel is not None:
            return trunk, float(self.max_foot_accel)
        total, leg = robot_masses(robot)
        return trunk, GRAVITY * self.zmp_tolerance * total / (max(leg, 1e-6) * h)


def robot_masses(robot) -> tuple[float, float]:
    """(whole robot, heaviest leg) masses in kg from the URDF's links (pinocchio's inertias: a
    joint's body with the fixed links merged into it)."""
    m = robot.model
    total = float(sum(m.inertias[j].mass for j in range(m.njoints)))
    legs = []
    for leg in robot.legs:
        v = {int(i) for i in leg.v_index}
        legs.append(sum(m.inertias[j].mass for j in range(1, m.njoints) if m.joints[j].idx_v in v))
    return total, float(max(legs))


def joint_velocity_limits(robot) -> np.ndarray:
    """(12,) URDF velocity limits of the leg joints in leg order (rad/s); inf where the URDF
    gives none (0 or negative)."""
    v = np.asarray(robot.model.velocityLimit, dtype=float)
    idx = np.array([i for leg in robot.legs for i in leg.v_index], dtype=np.intp)
    lim = v[idx]
    return np.where(lim > 0, lim, np.inf)


def _arrays(states) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    p = np.array([s.position for s in states], dtype=float).reshape(-1, 3)
    r = np.array([s.rotation for s in states], dtype=float).reshape(-1, 3, 3)
    q = np.array([np.asarray(s.joints).reshape(-1) for s in states], dtype=float).reshape(-1, 12)
    swing = np.array([int(s.swing) for s in states], dtype=int)
    return p, r, q, swing


def _foot_lengths(states) -> np.ndarray:
    """(S-1,) the farthest a foot travels in each interval along the planner's motion: straight
    up from a foothold to the apex and across, or across and straight down (motion.py)."""
    f = np.array([np.asarray(s.feet, dtype=float).reshape(4, 3) for s in states])
    d = np.diff(f, axis=0)
    return (np.linalg.norm(d[..., :2], axis=2) + np.abs(d[..., 2])).max(axis=1)


def quasi_static_phases(states) -> list[list[int]]:
    """The crawl's phases (lists of intervals k: state k to k+1) in which it moves along one
    smooth step: a run of body shifts (four feet down at both ends), or one foot's swing from
    a four-foot state to the next. A run in which several feet swing in turn (the paper's
    gait) is none: it never rests on four feet."""
    out: list[list[int]] = []
    run: list[int] = []
    swing_run = False
    for k in range(len(states) - 1):
        a, b = int(states[k].swing), int(states[k + 1].swing)
        kind = a >= 0 or b >= 0
        if run and kind != swing_run:
            out.append(run)
            run = []
        run.append(k)
        swing_run = kind
    if run:
        out.append(run)
    quasi = []
    for run in out:
        first, last = run[0], run[-1] + 1
        legs = {int(states[i].swing) for i in range(first, last + 1)} - {-1}
        ends = int(states[first].swing) < 0 and int(states[last].swing) < 0
        if not legs or (len(legs) == 1 and ends):
            quasi.append(run)
    return quasi


def _inverse_smooth_step(s: np.ndarray) -> np.ndarray:
    """u with 3u² − 2u³ = s (0 ≤ s ≤ 1), closed form."""
    return 0.5 - np.sin(np.arcsin(np.clip(1.0 - 2.0 * s, -1.0, 1.0)) / 3.0)


def state_durations(robot, states, timing: GaitTiming | None = None) -> np.ndarray:
    """(S-1,) seconds between consecutive states.

    Each interval lasts at least the largest of the trunk's distance over max_speed, its
    rotation over max_turn_rate, each joint's change over its velocity limit and MIN_STEP_S.
    Outside a quasi-static phase (the paper's gait) it also lasts half a swing where a foot
    lifts or lands, and a body shift where the trunk moves on four feet.

    A quasi-static phase (`quasi_static_phases`) moves along one smooth step by the way it
    has come, L in all (an interval's way: the farther of the trunk's, with a turn counted at
    TRUNK_RADIUS_M, and a foot's). It lasts at least a swing or a body shift and long enough
    that at the smooth step's peaks the trunk's and the swing foot's accelerations
    (6·L·ratio/T², ratio: its way over the interval's, the largest in the phase), the trunk's
    speed and rotation rate and every joint's speed (1.5·L·ratio/T) stay within their bounds.
    Each of its intervals lasts at least its share of that time: the time the smooth step
    takes to cover its way, so the states are reached when the replay reaches them."""
    t = GaitTiming() if timing is None else timing
    if len(states) < 2:
        return np.zeros(0)
    p, r, q, swing = _arrays(states)
    swing_s, shift_s = t.phases(robot.standing_height)
    dist = np.linalg.norm(np.diff(p, axis=0), axis=1)
    trunk = dist / t.max_speed
    rel = Rotation.from_matrix(r[:-1]).inv() * Rotation.from_matrix(r[1:])
    angle = rel.magnitude()
    turn = angle / t.max_turn_rate
    vlim = joint_velocity_limits(robot) * t.velocity_fraction
    dq = np.abs(np.diff(q, axis=0))
    joints = np.max(dq / vlim, axis=1)
    foot_moves = (swing[:-1] >= 0) | (swing[1:] >= 0)
    moves = (trunk > 0) | (turn > 0)
    base = np.maximum.reduce([trunk, turn, joints, np.full(len(trunk), MIN_STEP_S)])
    phase = np.where(foot_moves, swing_s / 2, np.where(moves, shift_s, 0.0))
    dt = np.maximum(base, phase)
    a_trunk, a_foot = t.accelerations(robot)
    foot = _foot_lengths(states)
    way = np.maximum(dist + angle * TRUNK_RADIUS_M, foot)
    for run in quasi_static_phases(states):
        k = np.asarray(run)
        total = float(way[k].sum())
        if total <= 1e-12:
            dt[k] = base[k]
            continue
        w = np.maximum(way[k], 1e-12)

        def peak(x: np.ndarray, k=k, w=w, total=total) -> float:
            return total * float(np.max(x[k] / w))  # L·ratio

        need = max(
            swing_s if foot_moves[k].any() else (shift_s if moves[k].any() else 0.0),
            math.sqrt(PEAK_ACCEL * peak(dist) / a_trunk),
            math.sqrt(PEAK_ACCEL * peak(foot) / a_foot),
            PEAK_SPEED * peak(dist) / t.max_speed,
            PEAK_SPEED * peak(angle) / t.max_turn_rate,
            PEAK_SPEED * total * float(np.max(dq[k] / w[:, None] / vlim)),
        )
        u = _inverse_smooth_step(np.concatenate([[0.0], np.cumsum(way[k])]) / total)
        dt[k] = np.maximum(base[k], need * np.diff(u))
    return dt


def state_times(robot, states, timing: GaitTiming | None = None) -> np.ndarray:
    """(S,) seconds from the first state to each state (see state_durations)."""
    if len(states) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(state_durations(robot, states, timing))])
