"""The time law (planning.timing): joint velocity limits, the trunk's speed bound and the
gait's phases time each state; a crawl's quasi-static phases keep the trunk's and the swing
foot's accelerations within their bounds; a lower speed bound never makes a state shorter."""

from __future__ import annotations

import numpy as np
import pytest

from hyperguider.planning.local_types import RobotState
from hyperguider.planning.timing import (
    MIN_STEP_S,
    GaitTiming,
    joint_velocity_limits,
    quasi_static_phases,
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
    fast = GaitTiming(max_speed=10.0, max_trunk_accel=100.0, max_foot_accel=100.0)
    dt = state_durations(go1, still, fast)
    # one body shift on four feet, its intervals timed as the smooth step covers them
    assert dt.sum() == pytest.approx(shift_s)
    np.testing.assert_allclose(
        dt,
        shift_s
        * np.diff(
            [0.0, 0.5 - np.sin(np.arcsin(1 / 3) / 3), 0.5 + np.sin(np.arcsin(1 / 3) / 3), 1.0]
        ),
    )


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


def _crawl(robot, shift: float = 0.04, lift: float = 0.06, stride: float = 0.12):
    """A crawl's states: four feet down, a body shift in two states, then one foot (FL) up to
    its apex and down a stride ahead, then the next shift."""
    q = np.array(robot.nominal_joints, dtype=float).reshape(4, 3)
    feet = np.array([[0.2, 0.15, 0.0], [0.2, -0.15, 0.0], [-0.2, 0.15, 0.0], [-0.2, -0.15, 0.0]])
    out, x = [], 0.0

    def add(swing, f, dq=0.0):
        out.append(
            RobotState(
                np.array([x, 0.0, 0.3]), np.eye(3), q + dq, f.copy(), np.ones(4, dtype=bool), swing
            )
        )

    add(-1, feet)
    for _ in range(2):
        for _ in range(2):
            x += shift / 2
            add(-1, feet)
        apex = feet.copy()
        apex[0] += [stride / 2, 0.0, lift]
        add(0, apex, 0.3)
        feet[0, 0] += stride
        add(-1, feet)
    return out


def test_a_crawls_phases_keep_accelerations_and_speeds_within_bounds(go1):
    states = _crawl(go1)
    timing = GaitTiming()
    a_trunk, a_foot = timing.accelerations(go1)
    assert 0.3 < a_trunk < 0.4 and 2.0 < a_foot < 3.0  # go1: 1 cm of ZMP at 0.27 m, 13 kg
    swing_s, shift_s = timing.phases(go1.standing_height)
    dt = state_durations(go1, states, timing)
    phases = quasi_static_phases(states)
    assert [len(k) for k in phases] == [2, 2, 2, 2]  # shift, swing, shift, swing
    p = np.array([s.position for s in states])
    f = np.array([s.feet for s in states])
    for k in phases:
        T = dt[k].sum()
        L = np.linalg.norm(np.diff(p[k[0] : k[-1] + 2], axis=0), axis=1).sum()
        d = np.diff(f[k[0] : k[-1] + 2, 0], axis=0)
        foot = (np.linalg.norm(d[:, :2], axis=1) + np.abs(d[:, 2])).sum()
        assert 6 * L / T**2 <= a_trunk * (1 + 1e-9)  # the smooth step's peak acceleration
        assert 1.5 * L / T <= timing.max_speed * (1 + 1e-9)
        assert 6 * foot / T**2 <= a_foot * (1 + 1e-9)
        if foot > 0:
            assert T >= swing_s - 1e-12 and foot == pytest.approx(2 * 0.06 + 0.12)
        else:
            assert T >= shift_s - 1e-12
    # the accelerations, not the paper's Froude phases, time this crawl: a ZMP tolerance
    # four times smaller makes each phase twice as long
    strict = state_durations(go1, states, GaitTiming(zmp_tolerance=0.0025))
    for k in phases:
        assert strict[k].sum() == pytest.approx(2 * dt[k].sum(), rel=1e-6)
    # the swing is slower than the paper's 2·sqrt(h/g): 6·0.24 m / 2.5 m/s² needs 0.76 s
    assert dt[phases[1]].sum() > 2 * swing_s


def test_the_papers_gait_keeps_its_per_state_timing(go1):
    """The paper's gait never rests on four feet between swings: the quasi-static bounds do
    not apply, and each state keeps the per-interval law (half a swing at least)."""
    states = _walk(go1, n=12)
    paper = [
        RobotState(s.position, s.rotation, s.joints, s.feet, s.on_surface, k % 4)
        for k, s in enumerate(states)
    ]
    assert quasi_static_phases(paper) == []
    swing_s, _ = GaitTiming().phases(go1.standing_height)
    a = state_durations(go1, paper, GaitTiming())
    b = state_durations(go1, paper, GaitTiming(zmp_tolerance=0.001))
    np.testing.assert_array_equal(a, b)
    assert np.all(a >= swing_s / 2 - 1e-12) and np.any(a == pytest.approx(swing_s / 2))
