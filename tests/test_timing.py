"""The time law (planning.timing): joint velocity limits, the trunk's speed bound and the
gait's phases time each state; a lower speed bound never makes a state shorter."""

from __future__ import annotations

import numpy as np
import pytest

from hyperguider.planning.local_types import RobotState
from hyperguider.planning.timing import (
    MIN_STEP_S,
    GaitTiming,
    joint_velocity_limits,
    state_durations,
    state_times,
)
from hyperguider.robot import load_robot


@pytest.fixture(scope="module")
def go1():
    return load_robot("go1")


def _walk(robot, n: int = 12, seed: int = 0) -> list[RobotState]:
    """States that move the trunk 2 cm each, some with a big joint jump, one leg swinging in
    every other state and four-foot shifts between them."""
    rng = np.random.default_rng(seed)
    q = np.array(robot.nominal_joints, dtype=float).reshape(4, 3)
    out = []
    for k in range(n):
        step = rng.normal(0.0, 0.05, (4, 3))
        if k % 4 == 2:
            step[1, 2] += 1.5  # a knee swings far: the velocity limit must set this state
        q = q + step
        out.append(
            RobotState(
                position=np.array([0.02 * k, 0.0, 0.3]),
                rotation=np.eye(3),
                joints=q.copy(),
                feet=np.zeros((4, 3)),
                on_surface=np.ones(4, dtype=bool),
                swing=(k % 4) if k % 2 else -1,
            )
        )
    return out


def test_no_joint_exceeds_its_velocity_limit_between_timed_states(go1):
    states = _walk(go1)
    for timing in (GaitTiming(), GaitTiming(max_speed=2.0, swing_s=0.0, shift_s=0.0)):
        t = state_times(go1, states, timing)
        assert np.all(np.diff(t) >= MIN_STEP_S)
        q = np.array([s.joints.reshape(-1) for s in states])
        rate = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        assert np.all(rate <= joint_velocity_limits(go1) * (1 + 1e-9))
    # the knee jump is what times those states once the phases allow it
    fast = state_durations(go1, states, GaitTiming(max_speed=2.0, swing_s=0.0, shift_s=0.0))
    vlim = joint_velocity_limits(go1)
    jump = np.abs(np.diff(q, axis=0)) / vlim
    np.testing.assert_allclose(fast[1::4], jump[1::4].max(axis=1))


def test_phases_bound_swings_and_shifts(go1):
    states = _walk(go1)
    swing_s, shift_s = GaitTiming().phases(go1.standing_height)
    assert swing_s == pytest.approx(2 * np.sqrt(go1.standing_height / 9.81))
    dt = state_durations(go1, states, GaitTiming(max_speed=10.0))
    # every interval here has a foot leaving or reaching the ground: at least half a swing
    assert np.all(dt >= swing_s / 2 - 1e-12)
    still = [
        RobotState(s.position, s.rotation, states[0].joints, s.feet, s.on_surface, -1)
        for s in states[:4]
    ]
    dt = state_durations(go1, still, GaitTiming(max_speed=10.0))
    np.testing.assert_allclose(dt, shift_s)  # a body shift on four feet


def test_a_lower_speed_never_makes_anything_faster(go1):
    states = _walk(go1, n=30, seed=3)
    prev = None
    for v in (2.0, 0.5, 0.3, 0.1, 0.02):
        dt = state_durations(go1, states, GaitTiming(max_speed=v))
        if prev is not None:
            assert np.all(dt >= prev - 1e-12)
        prev = dt
    slow = state_durations(go1, states, GaitTiming(max_speed=0.02))
    np.testing.assert_allclose(slow[slow > 0.5], 0.02 / 0.02)  # the speed bound binds at last


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="max_speed"):
        GaitTiming(max_speed=0.0)
    with pytest.raises(ValueError, match="velocity_fraction"):
        GaitTiming(velocity_fraction=1.5)
