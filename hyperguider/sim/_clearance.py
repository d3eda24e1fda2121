"""How close the plan itself keeps one of the robot's shapes to the scene: when a replay ends
with a shank touching a stair nose, this says whether the replay strayed or the plan left no
room (the planner accepts any clearance above zero)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ._model import SimModel

REACH_M = 0.05
"""Distances beyond this are reported as this (MuJoCo's distance query cut-off)."""


def planned_clearance(mujoco, sm: SimModel, state, shape: int) -> float:
    """Smallest distance (m) from robot shape `shape` to any scene geom with the robot at the
    planned `state` (kinematics only); for a last-link shape, points inside its foot's contact
    ball are the foot and do not count."""
    m = sm.model
    d = mujoco.MjData(m)
    d.qpos[:3] = state.position
    x, y, z, w = Rotation.from_matrix(np.asarray(state.rotation)).as_quat()
    d.qpos[3:7] = [w, x, y, z]
    d.qpos[sm.joint_qpos] = np.asarray(state.joints, dtype=float).reshape(12)
    mujoco.mj_kinematics(m, d)
    leg = int(sm.robot_leg[shape])
    ball = d.site_xpos[sm.ball_sites[leg]] if leg >= 0 and sm.robot_last_link[shape] else None
    fromto = np.zeros(6)
    best = REACH_M
    for g in np.flatnonzero(sm.geom_shape == shape):
        for h in np.flatnonzero(sm.geom_shape < 0):
            dist = float(mujoco.mj_geomDistance(m, d, int(g), int(h), REACH_M, fromto))
            if ball is not None and np.linalg.norm(fromto[:3] - ball) <= sm.ball_radius[leg]:
                continue
            best = min(best, dist)
    return best
