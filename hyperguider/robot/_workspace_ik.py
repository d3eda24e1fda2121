"""The leg IK a `RobotWorkspace` offers (a mixin, apart to keep each file one idea): one leg,
the four legs, the standing legs re-solved, a swing leg by continuation. Each of the batched
ones is one numba call (`_kinematics`): Python's per-call cost was most of a leg's solve,
and the crawl's motion checks solve about 36 legs a state."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hyperguider.robot import _kinematics as kin

if TYPE_CHECKING:
    from hyperguider.robot._model import Quadruped


class LegIK:
    """IK on a workspace's seed buffers (`_seed`, `_seeds4`) and its robot's chains."""

    robot: Quadruped
    _seed: list[np.ndarray]
    _chains: np.ndarray
    _seeds4: np.ndarray | None

    def leg_ik(
        self, leg_index: int, foot_in_trunk: np.ndarray, q_seed: np.ndarray | None = None
    ) -> tuple[np.ndarray, bool]:
        """Joint angles (3,) within limits putting leg `leg_index`'s foot at a trunk-frame point.

        Newton steps from q_seed (then the stance pose); ok is False when unreachable."""
        robot = self.robot
        target = np.asarray(foot_in_trunk, dtype=float).reshape(3)
        fallback = robot._seeds(leg_index)
        if q_seed is None:
            seeds = fallback
        else:
            seeds = self._seed[leg_index]
            seeds[0] = q_seed
            seeds[1:] = fallback
        q, ok = kin.leg_ik(self._chains[leg_index], target, seeds, kin.IK_TOL)
        return q, bool(ok)

    def full_ik(
        self, trunk_pose: np.ndarray, feet_world: np.ndarray, q_seed: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(12 joint angles, ok per leg (4,) bool) putting the feet at world points for a 4x4
        world trunk pose. q_seed: 12 joint angles (e.g. the previous state's)."""
        # Writable C-contiguous copies: one numba build of the kernel (tests/test_numba_warm.py)
        T = np.array(trunk_pose, dtype=float, order="C")
        feet = np.array(feet_world, dtype=float, order="C").reshape(4, 3)
        seed = None if q_seed is None else np.asarray(q_seed, dtype=float).reshape(12)
        joints = np.empty(12)
        ok = np.zeros(4, dtype=bool)
        seeds = self._seeds4
        if seeds is not None:  # one kernel call for the four legs, the frame change in it
            if seed is not None:
                seeds[:, 0] = seed.reshape(4, 3)
            first = 0 if seed is not None else 1
            kin.legs_ik_world(self._chains, T, feet, seeds, first, kin.IK_TOL, joints, ok)
            return joints, ok
        local = (feet - T[:3, 3]) @ T[:3, :3]
        for i in range(4):
            s = None if seed is None else seed[3 * i : 3 * i + 3]
            joints[3 * i : 3 * i + 3], ok[i] = self.leg_ik(i, local[i], s)
        return joints, ok

    def stance_ik(
        self, local: np.ndarray, legs: np.ndarray, joints: np.ndarray, step: float
    ) -> tuple[np.ndarray, int, bool]:
        """`joints` (12,) with `legs` (4,) bool re-solved for their trunk-frame foot points
        `local` (4, 3), each seeded with its own joints (it stays on its knee branch) and
        moving no joint more than `step` (rad). Returns (the joints, the first leg that
        failed or -1, whether it failed the IK rather than the step). One kernel call: the
        motion checks re-solve the standing legs at every configuration they sample."""
        out = np.array(joints, dtype=float).reshape(12)
        seeds = self._seeds4
        mask = np.asarray(legs, dtype=bool).reshape(4)
        if seeds is None:
            for i in np.flatnonzero(mask):
                q3, ok = self.leg_ik(int(i), local[i], out[3 * i : 3 * i + 3])
                if not ok:
                    return out, int(i), True
                if np.abs(q3 - out[3 * i : 3 * i + 3]).max() > step:
                    return out, int(i), False
                out[3 * i : 3 * i + 3] = q3
            return out, -1, False
        target = np.ascontiguousarray(local, dtype=float).reshape(4, 3)
        leg, ik = kin.stance_ik(self._chains, target, seeds, mask, float(step), kin.IK_TOL, out)
        return out, int(leg), bool(ik)

    def chain_ik(
        self, leg: int, targets: np.ndarray, q3: np.ndarray, step: float
    ) -> tuple[np.ndarray, int, bool]:
        """Leg `leg` solved by continuation along trunk-frame foot points `targets` (m, 3),
        from joints `q3`, no joint moving more than `step` (rad) between two points (a swing
        sampled along its way). Returns (the (m, 3) joints, valid up to the first point that
        failed, that point or -1, whether it failed the IK rather than the step)."""
        pts = np.ascontiguousarray(targets, dtype=float).reshape(-1, 3)
        out = np.empty_like(pts)
        seeds = self._seed[leg]
        seeds[1:] = self.robot._seeds(leg)
        q = np.array(q3, dtype=float).reshape(3)
        j, ik = kin.chain_ik(self._chains[leg], pts, seeds, q, float(step), kin.IK_TOL, out)
        return out, int(j), bool(ik)
