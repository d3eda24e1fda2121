"""The footholds of a local path, one meaning for every front end and export.

A foothold is where a standing foot is first seen at a new place, in path order: the start
stance, then each touch-down. A foot that comes back to a spot it left earlier makes a new
foothold (it stepped there again), and a swing foot at its apex is none. The viewer, the XR
client, the ROS 2 bag and the MCAP all list these same points."""

from __future__ import annotations

import numpy as np

SAME_PLACE = 1e-3
"""A standing foot that moved less than this (m) since its last foothold has not stepped."""


def footholds(states) -> list[tuple[int, int, np.ndarray]]:
    """(leg, state index, world point) of every foothold of `states` (local-path
    `RobotState`s), in path order."""
    out: list[tuple[int, int, np.ndarray]] = []
    last: list[np.ndarray | None] = [None] * 4
    for k, s in enumerate(states):
        feet = np.asarray(s.feet, dtype=float).reshape(4, 3)
        support = np.asarray(s.on_surface, dtype=bool).reshape(4)
        for leg in range(4):
            if leg == s.swing or not support[leg] or not np.all(np.isfinite(feet[leg])):
                continue
            if last[leg] is None or float(np.linalg.norm(feet[leg] - last[leg])) > SAME_PLACE:
                last[leg] = feet[leg].copy()
                out.append((leg, k, feet[leg].copy()))
    return out


def foothold_points(states) -> tuple[np.ndarray, np.ndarray]:
    """`footholds` as arrays for drawing: ((N, 3) world points, (N,) leg indices)."""
    holds = footholds(states)
    if not holds:
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    return np.array([p for _, _, p in holds]), np.array([leg for leg, _, _ in holds], np.int64)


__all__ = ["SAME_PLACE", "foothold_points", "footholds"]
