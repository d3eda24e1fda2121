"""The joint reference the replay tracks: the motion the planner checked between its states,
sampled densely and timed, rather than a straight line in joint space from state to state.

Between two states the planner (`planning.motion`, `validity_motion`) moves the trunk along
the straight line and shortest rotation between the two poses, keeps the standing feet where
they are (each standing leg re-solved by IK) and takes a swing foot straight up from its
foothold to the apex height, across, and straight down onto its touch-down; the state between
shows the foot at the apex above the midpoint. A straight line in joint space between two such
states drags a lifting foot across the tread and a landing one through the riser's edge, and
lets a standing foot wander as the trunk moves. So here each interval is cut into samples no
point of which moves more than `spacing` from the last, the joints at each solved by the
robot's IK (seeded with the previous sample: no branch switch), and the interval's samples
follow a smooth step in time (3u² − 2u³) over each phase (a run of body shifts, a swing), so
that the robot comes to rest where its support changes, as a quasi-static gait assumes, and
not at every state. An interval whose IK fails anywhere makes its phase joint-linear."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..planning.motion import interpolate_pose
from ..planning.timing import TRUNK_RADIUS_M

SPACING_M = 0.01
"""No foot or trunk point moves more than this between two reference samples."""
BRANCH_JUMP_RAD = 0.3
"""A joint that moves more than this between two samples has switched IK branch."""


@dataclass(frozen=True)
class Reference:
    """Dense timed joints (what the servos track) and the trunk pose they were solved for."""

    t: np.ndarray
    """(N,) seconds, strictly increasing, from 0."""
    q: np.ndarray
    """(N, 12) joint angles in the planner's order."""
    trunk: np.ndarray
    """(N, 4, 4) the trunk pose each sample's joints were solved for."""
    state_index: np.ndarray
    """(S,) the sample at which each planned state is reached."""
    state_t: np.ndarray
    """(S,) when each planned state is reached (a phase's ends keep their planned times)."""
    linear_intervals: int
    """Intervals that fell back to joint-linear (IK failed on the way)."""


def _polyline(points: list[np.ndarray], s: np.ndarray) -> np.ndarray:
    """Points a fraction `s` (n,) of the way along a polyline, by length."""
    pts = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    length = np.concatenate([[0.0], np.cumsum(seg)])
    if length[-1] <= 1e-12:
        return np.repeat(pts[:1], len(s), axis=0)
    return np.stack([np.interp(s * length[-1], length, pts[:, k]) for k in range(3)], axis=1)


def _foot_paths(a, b) -> list[list[np.ndarray]]:
    """Per leg, the foot's polyline from state a to state b: still for a standing foot, up and
    across to the apex for a lifting one, across and down for a landing one."""
    paths = []
    for leg in range(4):
        fa, fb = np.asarray(a.feet[leg], dtype=float), np.asarray(b.feet[leg], dtype=float)
        if b.swing == leg and a.swing != leg:  # lifts: fa is the foothold, fb the apex
            paths.append([fa, np.array([fa[0], fa[1], fb[2]]), fb])
        elif a.swing == leg and b.swing != leg:  # lands: fa is the apex, fb the touch-down
            paths.append([fa, np.array([fb[0], fb[1], fa[2]]), fb])
        else:
            paths.append([fa, fb])
    return paths


def _interval(ws, a, b, spacing: float) -> tuple[np.ndarray, float, np.ndarray] | None:
    """((n, 12) joints along the planner's motion from state a to b, the last row b's; the
    longest way a point moves; (n, 4, 4) the trunk poses they are for), or None when the IK
    fails on the way."""
    qa = np.asarray(a.joints, dtype=float).reshape(12)
    qb = np.asarray(b.joints, dtype=float).reshape(12)
    paths = _foot_paths(a, b)
    lengths = [float(np.sum(np.linalg.norm(np.diff(np.asarray(p), axis=0), axis=1))) for p in paths]
    Ta = interpolate_pose(a.position, a.rotation, b.position, b.rotation, 0.0)
    Tb = interpolate_pose(a.position, a.rotation, b.position, b.rotation, 1.0)
    turn = float(np.arccos(np.clip((np.trace(Ta[:3, :3].T @ Tb[:3, :3]) - 1) / 2, -1.0, 1.0)))
    trunk = float(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3])) + turn * TRUNK_RADIUS_M
    length = max(trunk, *lengths)
    n = max(1, math.ceil(length / spacing))
    s = np.linspace(0.0, 1.0, n + 1)[1:]
    feet = np.stack([_polyline(p, s) for p in paths], axis=1)  # (n, 4, 3)
    out = np.empty((n, 12))
    poses = np.array(
        [interpolate_pose(a.position, a.rotation, b.position, b.rotation, float(v)) for v in s]
    )
    q = qa.copy()
    for i in range(n - 1):
        T = poses[i]
        local = (feet[i] - T[:3, 3]) @ T[:3, :3]
        for leg in range(4):
            q3, ok = ws.leg_ik(leg, local[leg], q[3 * leg : 3 * leg + 3])
            if not ok or np.abs(q3 - q[3 * leg : 3 * leg + 3]).max() > BRANCH_JUMP_RAD:
                return None
            q[3 * leg : 3 * leg + 3] = q3
        out[i] = q
    if n > 1 and np.abs(qb - out[n - 2]).max() > BRANCH_JUMP_RAD:
        return None  # the planned state is on another branch than the way there
    out[n - 1] = qb
    return out, length, poses


def smooth_step(u: np.ndarray) -> np.ndarray:
    """3u² − 2u³: 0 → 1 with zero velocity at both ends."""
    return u * u * (3.0 - 2.0 * u)


def _phases(states) -> list[list[int]]:
    """Intervals (k: state k to k+1) grouped into phases: a run of body shifts (all four feet
    down at both ends), or a run of intervals in which a foot lifts, swings or lands."""
    out: list[list[int]] = []
    kind_before = None
    for k in range(len(states) - 1):
        kind = states[k].swing >= 0 or states[k + 1].swing >= 0
        if kind != kind_before:
            out.append([])
        out[-1].append(k)
        kind_before = kind
    return out


def build_reference(
    robot, states, times: np.ndarray, *, spacing: float = SPACING_M, motion: bool = True
) -> Reference:
    """The dense reference for `states` reached at `times` (seconds, from 0). Each phase
    (`_phases`) keeps its planned duration; within it the motion follows one smooth step by
    the way it has come (the robot stops where the support changes, not at every state).
    With `motion` False every interval is joint-linear in time (the exported trajectory as
    it stands)."""
    ws = robot.workspace()
    times = np.asarray(times, dtype=float)
    ts = [np.zeros(1)]
    qs = [np.asarray(states[0].joints, dtype=float).reshape(1, 12)]
    poses = [_pose(states[0])[None]]
    state_t = np.array(times, dtype=float)
    index = np.zeros(len(states), dtype=int)
    count, linear = 1, 0
    for phase in _phases(states) if motion else [[k] for k in range(len(states) - 1)]:
        parts = []
        for k in phase:
            got = _interval(ws, states[k], states[k + 1], spacing) if motion else None
            if got is None and motion:
                linear += 1
            parts.append(got)
        t0, t1 = float(times[phase[0]]), float(times[phase[-1] + 1])
        found = [p for p in parts if p is not None]
        if len(found) < len(parts) or sum(p[1] for p in found) <= 1e-9:
            for k in phase:  # joint-linear at the planned times
                ts.append(times[k + 1 : k + 2].copy())
                qs.append(np.asarray(states[k + 1].joints, dtype=float).reshape(1, 12))
                poses.append(_pose(states[k + 1])[None])
                count += 1
                index[k + 1] = count - 1
            continue
        total = sum(p[1] for p in found)
        done = 0.0
        for k, (rows, length, trunk) in zip(phase, found, strict=True):
            poses.append(trunk)
            frac = (done + length * np.linspace(0.0, 1.0, len(rows) + 1)[1:]) / total
            done += length
            u = np.array([_inverse_smooth_step(v) for v in frac])
            ts.append(t0 + u * (t1 - t0))
            qs.append(rows)
            count += len(rows)
            index[k + 1] = count - 1
            state_t[k + 1] = ts[-1][-1]
    t = np.concatenate(ts)
    q = np.concatenate(qs)
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    remap = np.cumsum(keep) - 1
    trunk = np.concatenate(poses)
    return Reference(t[keep], q[keep], trunk[keep], remap[index], state_t, linear)


def _pose(state) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = state.rotation, state.position
    return T


def _inverse_smooth_step(s: float) -> float:
    """u with smooth_step(u) = s (0 ≤ s ≤ 1), closed form."""
    s = min(max(float(s), 0.0), 1.0)
    return 0.5 - math.sin(math.asin(1.0 - 2.0 * s) / 3.0)
