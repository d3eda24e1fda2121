"""The time law: when a robot reaches each state of a local path.

The planner's states carry no time. A state lasts as long as its slowest requirement: the trunk
at no more than a maximum speed and turn rate, every joint within its URDF velocity limit
(`model.velocityLimit`, the joints moving linearly between states), and the gait's phases no
shorter than a real leg needs (a swing, a body shift). Exports and the physics replay take
their times from here. Format notes: docs/formats.md ("Time axis")."""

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

    def phases(self, standing_height: float) -> tuple[float, float]:
        """(swing, body shift) durations in seconds for a robot of this standing height."""
        unit = math.sqrt(max(float(standing_height), 0.0) / GRAVITY)
        swing = 2.0 * unit if self.swing_s is None else float(self.swing_s)
        shift = unit if self.shift_s is None else float(self.shift_s)
        return swing, shift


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


def state_durations(robot, states, timing: GaitTiming | None = None) -> np.ndarray:
    """(S-1,) seconds between consecutive states: the largest of the trunk's distance over
    max_speed, its rotation over max_turn_rate, each joint's change over its velocity limit,
    the phase minimum (half a swing where a foot lifts or lands, a body shift where the trunk
    moves on four feet) and MIN_STEP_S."""
    t = GaitTiming() if timing is None else timing
    if len(states) < 2:
        return np.zeros(0)
    p, r, q, swing = _arrays(states)
    swing_s, shift_s = t.phases(robot.standing_height)
    trunk = np.linalg.norm(np.diff(p, axis=0), axis=1) / t.max_speed
    rel = Rotation.from_matrix(r[:-1]).inv() * Rotation.from_matrix(r[1:])
    turn = rel.magnitude() / t.max_turn_rate
    vlim = joint_velocity_limits(robot) * t.velocity_fraction
    joints = np.max(np.abs(np.diff(q, axis=0)) / vlim, axis=1)
    foot_moves = (swing[:-1] >= 0) | (swing[1:] >= 0)
    moves = (trunk > 0) | (turn > 0)
    phase = np.where(foot_moves, swing_s / 2, np.where(moves, shift_s, 0.0))
    return np.maximum.reduce([trunk, turn, joints, phase, np.full(len(trunk), MIN_STEP_S)])


def state_times(robot, states, timing: GaitTiming | None = None) -> np.ndarray:
    """(S,) seconds from the first state to each state (see state_durations)."""
    if len(states) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(state_durations(robot, states, timing))])
