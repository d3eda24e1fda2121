"""Is a local-planner state one a real robot could take? (OMPL's state validity checker.)

A state is valid when (paper IV.B) at least three feet stand on a surface, every leg's IK
resolves within the joint limits, and nothing collides — here made strict enough for plans
that go to a robot:

- every collision shape of the robot is checked; a standing foot's sole may touch only the
  level ground in its foot patch, so a foot in a riser or a wall fails as 'foot'
  (`robot.sole`);
- no leg may touch another leg or the trunk ('self_collision', `robot.self_collision`);
- the swing leg is checked along its whole swing (lift-off → apex → touch-down), not only
  where the state shows it;
- where the joint limits allow the other knee branch, a leg that collides tries it.

A failure says which rule failed and, for IK, which limit, so the planner can push the
trunk the way that helps (`Verdict.push`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robot import CollisionWorld, Contact, RobotWorkspace
from .reasons import Reason


@dataclass(frozen=True)
class Verdict:
    """The outcome of one check."""

    joints: np.ndarray | None
    """(12,) joint angles when valid, else None."""
    reason: Reason = Reason.VALID
    """`Reason.VALID` ('') when valid, else why not (a text given here becomes its `Reason`)."""
    push: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Unit direction (or zero) the trunk should move to get out of the failure."""
    contacts: tuple[Contact, ...] = ()
    legs: tuple[int, ...] = ()
    """Legs that failed (IK), or whose swing collided."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "reason", Reason(self.reason))  # an unknown text raises here

    @property
    def valid(self) -> bool:
        return self.joints is not None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else np.zeros(3)


class StateValidityChecker:
    """Checks trunk pose + feet states for one robot in one collision world (per thread)."""

    def __init__(self, robot, workspace: RobotWorkspace, world: CollisionWorld) -> None:
        self.robot = robot
        self.ws = workspace
        self.world = world
        self._hips = np.array([leg.hip_in_trunk for leg in robot.legs], dtype=float)
        self._reach = np.array([leg.reach for leg in robot.legs], dtype=float)
        self._nominal = np.asarray(robot.nominal_feet_in_trunk, dtype=float)
        self._flip = [self._knee_flip_allowed(i) for i in range(4)]

    def _knee_flip_allowed(self, i: int) -> bool:
        leg = self.robot.legs[i]
        q = self.robot.nominal_joints[3 * i + 2]
        return bool(leg.lower[2] <= -q <= leg.upper[2]) and abs(q) > 0.2

    @staticmethod
    def trunk_pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rotation
        T[:3, 3] = position
        return T

    # ------------------------------------------------------------------------------ IK
    def _ik_failure(self, T: np.ndarray, feet: np.ndarray, ok: np.ndarray) -> Verdict:
        """Which limit the failing legs hit, and where the trunk should go: toward where the
        feet are asked to be, away from where the stance would put them (a foot too far below
        pulls the trunk down, one too high pushes it up, one too far out draws it over)."""
        bad = np.flatnonzero(~ok)
        hips = T[:3, 3] + self._hips @ T[:3, :3].T
        nominal = T[:3, 3] + self._nominal @ T[:3, :3].T
        pushes: list[np.ndarray] = []
        kinds: list[Reason] = []
        for i in bad:
            v = feet[i] - hips[i]
            dist = float(np.linalg.norm(v))
            if dist > 0.92 * self._reach[i]:
                kinds.append(Reason.REACH)
            elif dist < 0.45 * self._reach[i]:
                kinds.append(Reason.KNEE)
            else:
                kinds.append(Reason.HIP)
            pushes.append(_unit(feet[i] - nominal[i]))
        kind = max(set(kinds), key=kinds.count)
        return Verdict(None, kind, _unit(np.sum(pushes, axis=0)), (), tuple(int(i) for i in bad))

    def solve(
        self, position: np.ndarray, rotation: np.ndarray, feet: np.ndarray, seed: np.ndarray
    ) -> tuple[np.ndarray, Verdict | None]:
        """Joint angles for the feet, or the IK failure."""
        T = self.trunk_pose(position, rotation)
        joints, ok = self.ws.full_ik(T, feet, seed.reshape(-1))
        if not np.all(ok):
            return joints, self._ik_failure(T, feet, ok)
        return joints, None

    # ------------------------------------------------------------------------ collisions
    def _collision_push(self, position: np.ndarray, contacts: list[Contact]) -> np.ndarray:
        """Eq. 6 for N > 0: the mean of (q − p_k)/‖q − p_k‖ + n_k over the contacts."""
        terms = [_unit(position - c.point) + c.normal for c in contacts]
        return _unit(np.mean(terms, axis=0))

    def _flip_knee(self, T: np.ndarray, feet: np.ndarray, joints: np.ndarray, legs) -> np.ndarray:
        """The joints with the other knee branch for `legs` where it solves and is allowed."""
        out = joints.copy()
        local = (feet - T[:3, 3]) @ T[:3, :3]
        for i in legs:
            if not self._flip[i]:
                continue
            seed = joints[3 * i : 3 * i + 3].copy()
            seed[1], seed[2] = -seed[1], -seed[2]
            q, ok = self.ws.leg_ik(i, local[i], seed)
            if ok and np.sign(q[2]) != np.sign(joints[3 * i + 2]):
                out[3 * i : 3 * i + 3] = q
        return out

    def check(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        feet: np.ndarray,
        on_surface: np.ndarray,
        seed: np.ndarray,
        swing: int = -1,
        swing_path: np.ndarray | None = None,
    ) -> Verdict:
        """Validate one state; `swing_path` (n, 3): the swing foot's way to its touch-down,
        checked for IK and collisions with the trunk at this state's pose."""
        if int(np.count_nonzero(on_surface)) < 3:
            return Verdict(None, Reason.SUPPORT, np.array([0.0, 0.0, -1.0]))
        joints, failure = self.solve(position, rotation, feet, seed)
        if failure is not None:
            return failure
        T = self.trunk_pose(position, rotation)
        robot = self.robot
        contacts = self.ws.collide(self.world, robot.configuration(T, joints), standing=on_surface)
        if contacts:
            legs = {c.leg for c in contacts if c.leg >= 0}
            if legs and any(self._flip[i] for i in legs):
                flipped = self._flip_knee(T, feet, joints, legs)
                if not np.array_equal(flipped, joints):
                    again = self.ws.collide(
                        self.world, robot.configuration(T, flipped), standing=on_surface
                    )
                    if not again:
                        joints, contacts = flipped, []
                    elif len(again) < len(contacts):
                        contacts = again
        if contacts:
            # Strict feet (issue 20): a foot against a riser or wall is its own reason.
            feet_only = all(c.foot and c.obstacle is None for c in contacts)
            reason = Reason.FOOT if feet_only else Reason.COLLISION
            return Verdict(None, reason, self._collision_push(position, contacts), tuple(contacts))
        # Self-collision (issue 20): legs against legs and the trunk, less the SRDF's pairs.
        mine = self.ws.self_collisions(robot.configuration(T, joints))
        if mine:
            legs = tuple(sorted({i for c in mine for i in c.legs if i >= 0}))
            return Verdict(None, Reason.SELF_COLLISION, np.zeros(3), (), legs)
        if swing >= 0 and swing_path is not None and len(swing_path):
            bad = self._check_swing(T, joints, swing, swing_path)
            if bad is not None:
                return bad
        return Verdict(joints)

    def _check_swing(
        self, T: np.ndarray, joints: np.ndarray, leg: int, path: np.ndarray
    ) -> Verdict | None:
        robot = self.robot
        local = (path - T[:3, 3]) @ T[:3, :3]
        q3 = joints[3 * leg : 3 * leg + 3].copy()
        j = joints.copy()
        for p in local:
            q3, ok = self.ws.leg_ik(leg, p, q3)
            if not ok:
                feet = np.zeros((4, 3))
                feet[leg] = T[:3, 3] + T[:3, :3] @ p
                v = self._ik_failure(T, feet, np.arange(4) != leg)
                return Verdict(None, Reason.SWING, v.push, (), (leg,))
            j[3 * leg : 3 * leg + 3] = q3
            contacts = self.ws.collide_leg(self.world, robot.configuration(T, j), leg)
            if contacts:
                push = self._collision_push(T[:3, 3], contacts)
                return Verdict(None, Reason.SWING, push, tuple(contacts), (leg,))
            if self.ws.self_collisions(robot.configuration(T, j)):  # issue 20
                return Verdict(None, Reason.SELF_COLLISION, np.zeros(3), (), (leg,))
        return None


__all__ = ["StateValidityChecker", "Verdict"]
