"""The validity checker's motion rules (`StateValidityChecker` inherits them): the configurations
between two states and along a swing, sampled as `motion` lays them out, each checked for IK by
continuation, joint continuity, collisions and balance. Here, apart from the rules on one
state, to keep each file one idea; `Verdict`, what every rule returns, lives here too."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..robot import Contact
from ..robot.sole import MAX_STANCE_SOLE_DEPTH
from .balance import support_margin
from .motion import pose_steps, swing_points
from .reasons import Reason

if TYPE_CHECKING:
    from .local_types import RobotState


@dataclass(frozen=True)
class Verdict:
    """The outcome of one check."""

    joints: np.ndarray | None
    """(12,) joint angles when valid, else None."""
    reason: Reason = Reason.VALID
    """`Reason.VALID` ('') when valid, else why not (a text given here becomes its `Reason`):
    'motion' is a collision between two states, 'foot' only feet touching the scene outside
    their foot patch (a riser, a wall, a nosing edge)."""
    push: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Unit direction (or zero) the trunk should move to get out of the failure."""
    contacts: tuple[Contact, ...] = ()
    legs: tuple[int, ...] = ()
    """Legs that failed (IK, continuity), or whose swing collided."""
    landing: np.ndarray | None = None
    """(3,) the swing leg's joints at its touch-down, found along its checked swing."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "reason", Reason(self.reason))  # an unknown text raises here

    @property
    def valid(self) -> bool:
        return self.joints is not None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.zeros(3)


def _flat(v: np.ndarray) -> np.ndarray:
    return _unit(np.array([v[0], v[1], 0.0]))


@dataclass
class _Chain:
    """A swing solved along its way: a trunk pose and 12 joints per sample."""

    poses: list[np.ndarray]
    joints: np.ndarray
    new_level: np.ndarray
    """(n,) bool: the trunk moved since the last sample (and has not yet arrived)."""
    apex: int


class _Line:
    """The trunk's way between two poses, as `motion.interpolate_pose` lays it out (the same
    poses bit for bit), the rotation's logarithm taken once instead of at every sample."""

    def __init__(self, p0: np.ndarray, R0: np.ndarray, p1: np.ndarray, R1: np.ndarray) -> None:
        self.p0, self.p1, self.R0 = np.asarray(p0), np.asarray(p1), np.asarray(R0)
        self.w = pin.log3(self.R0.T @ R1)

    def at(self, u: float) -> np.ndarray:
        """4x4 trunk pose a fraction `u` of the way."""
        T = np.eye(4)
        T[:3, :3] = self.R0 @ pin.exp3(u * self.w)
        T[:3, 3] = (1.0 - u) * self.p0 + u * self.p1
        return T


class MotionRules:
    """The motion rules; mixed into `StateValidityChecker`, whose state they use."""

    def _stance_ik(
        self, T: np.ndarray, feet: np.ndarray, legs: np.ndarray, joints: np.ndarray
    ) -> tuple[np.ndarray, Verdict | None]:
        """`joints` with `legs` re-solved for their feet at trunk pose T, seeded with their
        current values (so they stay on their branch); continuity-checked."""
        local = (feet - T[:3, 3]) @ T[:3, :3]
        out, i, ik = self.ws.stance_ik(local, legs, joints, self.joint_step_max)
        if i < 0:
            return out, None
        if ik:
            ok_mask = np.ones(4, dtype=bool)
            ok_mask[i] = False
            return out, self._ik_failure(T, feet, ok_mask)
        return out, Verdict(None, Reason.CONTINUITY, np.zeros(3), (), (i,))

    def _motion_collision(
        self,
        T: np.ndarray,
        joints: np.ndarray,
        standing: np.ndarray,
        q: np.ndarray | None = None,
        *,
        self_checked: bool = False,
    ) -> Verdict | None:
        """A collision (strict feet: `standing` soles only on their patch) or a self-collision
        (unless `self_checked`: the caller found none at `q`) of one configuration between
        two states."""
        if q is None:
            q = self.robot.configuration(T, joints)
        if not self_checked and self.ws.self_collisions(q):
            return Verdict(None, Reason.SELF_COLLISION, np.zeros(3))
        contacts = self.ws.collide(
            self.world, q, standing=standing, sole_depth=MAX_STANCE_SOLE_DEPTH
        )
        if not contacts:
            return self._near(T, joints, q)
        push = self._collision_push(T[:3, 3], contacts)
        return Verdict(None, Reason.MOTION, push, tuple(contacts))

    def _near(
        self, T: np.ndarray, joints: np.ndarray, q: np.ndarray | None = None
    ) -> Verdict | None:
        """With a `clearance`, a leg's shape other than its sole closer than that to the world
        is a collision (pushed away from it), else None."""
        if self.clearance <= 0:
            return None
        if q is None:
            q = self.robot.configuration(T, joints)
        contacts = self.ws.near(self.world, q, self.clearance)
        if not contacts:
            return None
        return Verdict(
            None, Reason.COLLISION, self._collision_push(T[:3, 3], contacts), tuple(contacts)
        )

    def _motion(
        self, previous: RobotState, state: RobotState, joints: np.ndarray
    ) -> Verdict | None:
        """The trunk's way from the previous pose to this one with the feet planted."""
        p0, R0, p1, R1 = previous.position, previous.rotation, state.position, state.rotation
        n = pose_steps(p0, R0, p1, R1, self._radius, self.spacing)
        if n <= 1:
            return None
        planted = self._standing(state) & self._standing(previous)
        q = np.asarray(previous.joints, dtype=float).reshape(12).copy()
        line = _Line(p0, R0, p1, R1)
        loose = np.repeat(~planted, 3)  # not planted in both (none in a crawl): interpolated
        before = previous.joints.reshape(-1)
        for j in range(1, n):
            u = j / n
            T = line.at(u)
            if loose.any():
                q = np.where(loose, (1 - u) * before + u * joints, q)
            q, v = self._stance_ik(T, state.feet, planted, q)
            cfg = self.robot.configuration(T, q)
            if v is None:
                v = self._motion_collision(T, q, planted, cfg)
            if v is None:
                v = self._balance(T, q, state.feet, planted, cfg)
            if v is not None:
                return v
        return None

    def _swing_chain(
        self, previous: RobotState, state: RobotState
    ) -> tuple[_Chain, Verdict | None]:
        """The swing solved along its way by continuation: the trunk moving from the previous
        pose to this one while the foot rises and travels to the apex, still while it drops;
        the standing legs re-solved whenever the trunk moved."""
        k = state.swing
        pts, progress, apex = swing_points(
            previous.feet[k], float(state.feet[k, 2]), state.touchdown, self.spacing
        )
        p0, R0, p1, R1 = previous.position, previous.rotation, state.position, state.rotation
        n = pose_steps(p0, R0, p1, R1, self._radius, self.spacing)
        levels = np.ceil(progress * n - 1e-9) / n
        stance = self._standing(state)
        q = np.asarray(previous.joints, dtype=float).reshape(12).copy()
        poses: list[np.ndarray] = []
        out = np.empty((len(pts), 12))
        new = np.zeros(len(pts), dtype=bool)
        level = 0.0
        T = self.trunk_pose(p0, R0)
        line = _Line(p0, R0, p1, R1)
        chain = _Chain(poses, out, new, apex)
        # The points in runs of one trunk pose: the standing legs re-solved where the trunk
        # moved, then the run's swing-leg IK by continuation in one kernel call.
        cuts = np.flatnonzero(np.diff(levels) != 0) + 1
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(pts)], strict=True):
            u = levels[a]
            if u != level:
                level = float(u)
                T = line.at(level)
                if level >= 1.0:
                    T = self.trunk_pose(p1, R1)
                q, v = self._stance_ik(T, state.feet, stance, q)
                if v is not None:
                    return chain, v
                new[a] = level < 1.0
            local = np.stack([T[:3, :3].T @ (point - T[:3, 3]) for point in pts[a:b]])
            q3s, bad, ik = self.ws.chain_ik(k, local, q[3 * k : 3 * k + 3], self.joint_step_max)
            end = b if bad < 0 else a + bad
            out[a:end] = q
            out[a:end, 3 * k : 3 * k + 3] = q3s[: end - a]
            poses.extend([T] * (end - a))
            if bad >= 0:
                if ik:
                    feet = np.zeros((4, 3))
                    feet[k] = pts[end]
                    v = self._ik_failure(T, feet, np.arange(4) != k)
                    return chain, Verdict(None, Reason.SWING, v.push, (), (k,))
                return chain, Verdict(None, Reason.CONTINUITY, np.zeros(3), (), (k,))
            q[3 * k : 3 * k + 3] = q3s[-1]
        return chain, None

    def _swing_samples(self, state: RobotState, chain: _Chain) -> Verdict | None:
        """Collisions and balance along a solved swing (the touch-down point itself is the
        next state's to check, the foot standing there). Balance is computed again once the
        foot has moved far enough since the last computation to use up the margin found
        there (only the swing leg moves while the trunk holds), and wherever the trunk moved."""
        k = state.swing
        stance = self._standing(state)
        support = np.asarray(state.feet)[stance]
        per_sample = 2.0 * self._leg_share * self.spacing
        spare = -1.0
        for i in range(len(chain.joints) - 1):
            T, q = chain.poses[i], chain.joints[i]
            cfg = self.robot.configuration(T, q)
            contacts = self.ws.collide_leg(self.world, cfg, k)
            if contacts:
                push = self._collision_push(T[:3, 3], contacts)
                return Verdict(None, Reason.SWING, push, tuple(contacts), (k,))
            v = self._near(T, q, cfg)
            if v is not None:
                return replace(v, reason=Reason.SWING, legs=(k,))
            if self.ws.self_collisions(cfg):  # issue 20
                return Verdict(None, Reason.SELF_COLLISION, np.zeros(3), (), (k,))
            spare -= per_sample
            if chain.new_level[i]:
                v = self._motion_collision(T, q, stance, cfg, self_checked=True)
                if v is not None:
                    return v
                spare = -1.0
            if spare < 0.0:
                spare = support_margin(support, self.com(T, q, cfg)) - self.margin
                if spare < -1e-9:
                    return self._balance(T, q, state.feet, stance, cfg)
        return None


__all__ = ["MotionRules", "Verdict"]
