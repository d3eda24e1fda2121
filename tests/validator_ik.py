"""Test helpers that move a validator robot's feet: pinocchio leg IK and the state dict of a
configuration, for tampering exported paths and building paths by hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def foot_ik(robot, q: np.ndarray, leg: int, target: np.ndarray) -> np.ndarray:
    """q with `leg`'s joints moved so that its foot point is at `target` (damped Newton from
    q's angles, no joint limits: a tamper may leave them)."""
    m, d, fid = robot.model, robot.data, robot.foot_frames[leg]
    q = q.copy()
    for _ in range(100):
        pin.forwardKinematics(m, d, q)
        pin.updateFramePlacements(m, d)
        err = np.asarray(target, float) - d.oMf[fid].translation
        if np.linalg.norm(err) < 1e-10:
            break
        J = pin.computeFrameJacobian(m, d, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, robot.idx_v[leg]]
        q[robot.idx_q[leg]] += np.linalg.solve(J.T @ J + 1e-9 * np.eye(3), J.T @ err)
    assert np.linalg.norm(err) < 1e-8, "foot target out of reach"
    return q


def state_dict(robot, q: np.ndarray, swing: int) -> dict:
    """A `hyperguider-path` state (trunk pose, joints, swing leg) of configuration q."""
    x, y, z, w = q[3:7]
    return {
        "position": q[:3].tolist(),
        "wxyz": [w, x, y, z],
        "joints": q[robot.idx_q].tolist(),
        "swing": swing,
    }
