"""The motion between two local-planner states, as the configurations a checker samples.

A state is a snapshot; the robot also has to get from one to the next. Between two states the
trunk moves along the straight line and the shortest rotation between their poses, the
standing feet stay where they are, and a swing foot goes straight up from its foothold to the
apex height, across, and straight down onto its touch-down (the path
`TerrainModel.swing_arc` describes; the state shows the foot above the midpoint). The trunk
moves while the foot rises and travels to the apex (the state's pose is reached there) and
holds still while it drops, since the touch-down state keeps the swing state's trunk pose.

Samples are spaced so that no point of the robot moves more than `spacing` (1 cm by default)
between two checked configurations: the trunk's by its translation plus its rotation times
the robot's radius, a swing foot's by its path length."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def pose_steps(
    p0: np.ndarray, R0: np.ndarray, p1: np.ndarray, R1: np.ndarray, radius: float, spacing: float
) -> int:
    """How many equal steps the trunk motion between two poses needs so that no point within
    `radius` of the trunk origin moves more than `spacing` per step (at least 1)."""
    move = float(np.linalg.norm(np.asarray(p1) - p0))
    turn = float(np.linalg.norm(pin.log3(np.asarray(R0).T @ R1)))
    return max(1, math.ceil((move + turn * radius) / spacing - 1e-9))


def interpolate_pose(
    p0: np.ndarray, R0: np.ndarray, p1: np.ndarray, R1: np.ndarray, u: float
) -> np.ndarray:
    """4x4 trunk pose a fraction `u` of the way from (p0, R0) to (p1, R1)."""
    T = np.eye(4)
    T[:3, :3] = R0 @ pin.exp3(u * pin.log3(np.asarray(R0).T @ R1))
    T[:3, 3] = (1.0 - u) * np.asarray(p0) + u * np.asarray(p1)
    return T


def swing_points(
    lift: np.ndarray, apex_z: float, land: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """The swing foot's way from `lift` (excluded: it stood there) to `land` (included, the
    last point): straight up to `apex_z`, across, straight down, at most `spacing` apart.
    Returns (points (n, 3), the trunk's progress (n,) in [0, 1] at each point, the index of
    the apex point above the midpoint)."""
    lift = np.asarray(lift, dtype=float)
    land = np.asarray(land, dtype=float)
    top_lift = np.array([lift[0], lift[1], apex_z])
    top_land = np.array([land[0], land[1], apex_z])
    mid = (top_lift + top_land) / 2
    legs = [(lift, top_lift), (top_lift, mid), (mid, top_land), (top_land, land)]
    pts: list[np.ndarray] = []
    apex = 0
    for k, (a, b) in enumerate(legs):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing - 1e-9))
        u = np.arange(1, n + 1) / n
        pts.extend(a + u[:, None] * (b - a))
        if k == 1:
            apex = len(pts) - 1
    out = np.asarray(pts)
    length = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(out, axis=0), axis=1))])
    length += float(np.linalg.norm(out[0] - lift))
    progress = np.clip(length / max(length[apex], 1e-12), 0.0, 1.0)
    return out, progress, apex


__all__ = ["interpolate_pose", "pose_steps", "swing_points"]
