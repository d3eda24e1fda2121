"""Replay the crawl's accepted states through the checks as they were before speed's round 2
(issue 20): would the old code refuse any state the new code accepts? The old functions are
kept here, not in the package: Quadruped.configuration (pinocchio SE3ToXYZQUAT), the motion
line's pose (pinocchio exp3), full_ik's numpy frame change; and the old numpy trunk_pose
(`old_trunk_pose`, for comparing poses). Runs the learning loop (10 iterations at most) per
robot, records every accepted verdict, then re-checks each (state, previous) with the old
functions patched in and counts refusals and the largest joint difference.

    PYTHONPATH=$PWD python benchmarks/replay_old_checks.py go1,go2,a1"""

import math
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin

from hyperguider import Session
from hyperguider.errors import RobotError
from hyperguider.planning import terrain as tm
from hyperguider.planning import validity
from hyperguider.planning import validity_motion as _vm
from hyperguider.planning.local_types import gait_params
from hyperguider.robot import _kinematics as _kin
from hyperguider.robot import _workspace_ik as _wik
from hyperguider.robot._model import Quadruped


def old_configuration(self, trunk_pose, joints):
    T = np.asarray(trunk_pose, dtype=float)
    j = np.asarray(joints, dtype=float).reshape(-1)
    if T.shape != (4, 4) or j.shape != (12,):
        raise RobotError("shape")
    q = np.zeros(self.model.nq)
    q[:7] = pin.SE3ToXYZQUAT(pin.SE3(T[:3, :3], T[:3, 3]))
    q[self.joint_q_index] = j
    return q


def old_trunk_pose(self, xy, z_hint, yaw):
    p = np.array([xy[0], xy[1], z_hint])
    pts, mean = self.ground_under_hips(p, yaw, z_hint + 0.05)
    flat = pts.reshape(-1, 3)
    ok = np.isfinite(flat[:, 2])
    if ok.sum() < 3 or np.isfinite(mean).sum() < 2:
        return None
    R = tm.yaw_frame(yaw)
    local = (flat[ok] - p) @ R
    A = np.empty((len(local), 3))
    A[:, 0] = 1.0
    A[:, 1:] = local[:, :2]
    try:
        coef = np.linalg.solve(A.T @ A, A.T @ flat[ok, 2])
    except np.linalg.LinAlgError:
        return None
    pitch = max(-self.max_tilt, min(self.max_tilt, -math.atan(coef[1])))
    roll = max(-self.max_tilt, min(self.max_tilt, math.atan(coef[2])))
    return coef[0] + self.standing_height / max(
        math.cos(pitch) * math.cos(roll), 0.5
    ), pin.rpy.rpyToMatrix(roll, pitch, yaw)


OLD = {"configuration": old_configuration}
EXTRA_OLD = []  # (owner, name, fn) added by later changes


def main(robot, gait="crawl"):
    params = replace(gait_params(gait), time_budget_s=None)
    cap = []
    cc = validity.StateValidityChecker.check_crawl

    def rec(self, state, previous=None):
        v = cc(self, state, previous)
        if v.valid:
            cap.append((self, state, previous, v))
        return v

    validity.StateValidityChecker.check_crawl = rec
    with Session("stairs10", robot, autoplan=False, params=params) as s:
        res = s.learn(10)
        final = list(s.result.states)
    validity.StateValidityChecker.check_crawl = cc
    new_cfg = Quadruped.configuration
    Quadruped.configuration = old_configuration
    saved = [(o, n, o.__dict__[n]) for o, n, _ in EXTRA_OLD]
    for o, n, f in EXTRA_OLD:
        setattr(o, n, f)
    refused, worst = 0, 0.0
    reasons = {}
    try:
        for chk, st, pv, v in cap:
            w = chk.check_crawl(st, pv)
            if not w.valid:
                refused += 1
                reasons[str(w.reason)] = reasons.get(str(w.reason), 0) + 1
            else:
                worst = max(worst, float(np.abs(np.asarray(w.joints) - v.joints).max()))
    finally:
        Quadruped.configuration = new_cfg
        for o, n, f in saved:
            setattr(o, n, f)
    # the terrain poses of the final path's states, old against new
    its = res.iterations
    print(
        f"{robot}: converged={res.converged} iterations={len(its)} "
        f"requests={[int(i.requests) for i in its]} "
        f"states={len(final)}; accepted verdicts replayed through the old checks: {len(cap)}, "
        f"refused {refused} {reasons}, largest joint difference {worst:.2g}"
    )


# Round 2's later changes: the old _Line.at and the old full_ik (numpy frame change).


def _old_at(self, u):
    T = np.eye(4)
    T[:3, :3] = self.R0 @ pin.exp3(u * self.w)
    T[:3, 3] = (1.0 - u) * self.p0 + u * self.p1
    return T


def _old_full_ik(self, trunk_pose, feet_world, q_seed=None):
    T = np.asarray(trunk_pose, dtype=float)
    feet = np.asarray(feet_world, dtype=float).reshape(4, 3)
    local = (feet - T[:3, 3]) @ T[:3, :3]
    seed = None if q_seed is None else np.asarray(q_seed, dtype=float).reshape(12)
    joints = np.empty(12)
    ok = np.zeros(4, dtype=bool)
    seeds = self._seeds4
    if seed is not None:
        seeds[:, 0] = seed.reshape(4, 3)
    _kin.legs_ik(self._chains, local, seeds, 0 if seed is not None else 1, _kin.IK_TOL, joints, ok)
    return joints, ok


EXTRA_OLD += [(_vm._Line, "at", _old_at), (_wik.LegIK, "full_ik", _old_full_ik)]

if __name__ == "__main__":
    for r in sys.argv[1].split(","):
        main(r)

    print("patched old:", [n for _, n, _ in EXTRA_OLD] + ["configuration"])
