"""Is a local-planner state one a real robot could take, and can it get there from the state
before? (OMPL's state validity checker, with a motion validator.)

A state is valid when (paper IV.B) at least three feet stand on a surface, every leg's IK
resolves within the joint limits, and nothing collides — here made strict enough for plans
that go to a robot. The rules, in the order `check` runs them (each a method, so a rule is
one call to add):

- support (`_support`): every foot that is not swinging stands on a surface (a foot with no
  ground under it fails the state, it never hangs), a swing lands on a surface, and a swing
  starts only from a state with all four feet down;
- IK (`solve`), seeded with the state's joints (the previous state's, so a planted leg keeps
  its knee branch);
- the swing (`_swing_chain`): the swing foot's whole way (lift-off, travel, drop) solved by
  continuation from where it stood, so its joints stay on their branch;
- continuity (`_continuity`): no joint of a planted leg moves more than `joint_step_max`
  between two states (or two checked configurations in between);
- collisions (`_collisions`): every collision shape of the robot except the feet's contact
  elements (see `robot.geometry`); only in a first state, where the joint limits allow the
  other knee branch, a leg that collides may take it (a planted leg never switches);
- balance (`_balance`): the whole-body centre of mass, projected along gravity, at least
  `margin` inside the standing feet's polygon (`balance`);
- the motion from the previous state (`_motion`, `_swing_samples`): configurations
  interpolated between the two (`motion`), no robot point moving more than `spacing` between
  two of them, each checked for IK, continuity, collisions and balance.

A failure says which rule failed and, for IK, which limit, so the planner can push the
trunk the way that helps (`Verdict.push`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..robot import CollisionWorld, Contact, RobotWorkspace
from .balance import inward, stance_margin, support_margin
from .motion import interpolate_pose, pose_steps, swing_points

if TYPE_CHECKING:
    from .local_types import RobotState

DEFAULT_MARGIN = 0.02
"""Balance margin (m) before scaling with the stance (`balance.stance_margin`)."""
DEFAULT_JOINT_STEP = 0.3
"""Largest change (rad) of any joint of a planted leg between two checked configurations."""
DEFAULT_SPACING = 0.01
"""Largest move (m) of any robot point between two checked configurations of a motion."""


@dataclass(frozen=True)
class Verdict:
    """The outcome of one check."""

    joints: np.ndarray | None
    """(12,) joint angles when valid, else None."""
    reason: str = ""
    """'' when valid, else 'support', 'reach', 'knee', 'hip', 'collision', 'swing',
    'continuity', 'balance' or 'motion' (a collision between two states)."""
    push: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Unit direction (or zero) the trunk should move to get out of the failure."""
    contacts: tuple[Contact, ...] = ()
    legs: tuple[int, ...] = ()
    """Legs that failed (IK, continuity), or whose swing collided."""
    landing: np.ndarray | None = None
    """(3,) the swing leg's joints at its touch-down, found along its checked swing."""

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


class StateValidityChecker:
    """Checks trunk pose + feet states for one robot in one collision world (per thread)."""

    def __init__(
        self,
        robot,
        workspace: RobotWorkspace,
        world: CollisionWorld,
        *,
        margin: float = DEFAULT_MARGIN,
        joint_step_max: float = DEFAULT_JOINT_STEP,
        spacing: float = DEFAULT_SPACING,
    ) -> None:
        self.robot = robot
        self.ws = workspace
        self.world = world
        self._hips = np.array([leg.hip_in_trunk for leg in robot.legs], dtype=float)
        self._reach = np.array([leg.reach for leg in robot.legs], dtype=float)
        self._nominal = np.asarray(robot.nominal_feet_in_trunk, dtype=float)
        self._flip = [self._knee_flip_allowed(i) for i in range(4)]
        self.margin = stance_margin(self._nominal, margin)
        """The balance margin (m) this robot gets."""
        self.joint_step_max = float(joint_step_max)
        self.spacing = float(spacing)
        trunk = np.linalg.norm(np.abs(robot.trunk_center) + robot.trunk_half_extents)
        feet = np.linalg.norm(self._nominal, axis=1).max()
        self._radius = float(max(trunk, feet))
        """No robot point is farther than this from the trunk origin (m, about)."""
        model = robot.model
        legs = [sum(model.inertias[j].mass for j in leg.joint_ids) for leg in robot.legs]
        self._leg_share = float(max(legs) / max(pin.computeTotalMass(model), 1e-9))
        """The heaviest leg's share of the robot's mass: a swing foot moving by x moves the
        centre of mass by at most about this times x (twice it is allowed for, since a knee
        may move more than the foot)."""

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

    # ---------------------------------------------------------------------------- check
    def check(self, state: RobotState, previous: RobotState | None = None) -> Verdict:
        """Validate `state`, and, given the state before it, the motion from there."""
        v = self._support(state, previous)
        if v is not None:
            return v
        joints, v = self.solve(state.position, state.rotation, state.feet, state.joints)
        if v is not None:
            return v
        chain = None
        if previous is not None and state.swing >= 0 and previous.swing != state.swing:
            chain, v = self._swing_chain(previous, state)
            if v is not None:
                return v
            joints = chain.joints[chain.apex].copy()
        if previous is not None:
            v = self._continuity(joints, state, previous)
            if v is not None:
                return v
        T = self.trunk_pose(state.position, state.rotation)
        joints, v = self._collisions(T, state.feet, joints, flip=previous is None)
        if v is not None:
            return v
        v = self._balance(T, joints, state.feet, self._standing(state))
        if v is not None:
            return v
        if previous is not None:
            v = (
                self._swing_samples(state, chain)
                if chain is not None
                else self._motion(previous, state, joints)
            )
            if v is not None:
                return v
        landing = None if chain is None else chain.joints[-1, 3 * state.swing : 3 * state.swing + 3]
        return Verdict(joints, landing=None if landing is None else landing.copy())

    # -------------------------------------------------------------------------- support
    @staticmethod
    def _standing(state: RobotState) -> np.ndarray:
        """(4,) bool: the feet the robot stands on in `state`."""
        out = np.asarray(state.on_surface, dtype=bool).copy()
        if state.swing >= 0:
            out[state.swing] = False
        return out

    def _support(self, state: RobotState, previous: RobotState | None) -> Verdict | None:
        stance = np.arange(4) != state.swing
        on = np.asarray(state.on_surface, dtype=bool)
        if int(np.count_nonzero(on & stance)) < 3:
            return Verdict(None, "support", np.array([0.0, 0.0, -1.0]))
        hanging = np.flatnonzero(stance & ~on)
        if len(hanging):  # a foot with no ground under it: move the trunk away from there
            i = int(hanging[0])
            return Verdict(None, "support", _flat(state.position - state.feet[i]), (), (i,))
        if state.swing >= 0:
            if state.touchdown is None or not state.touchdown_on:
                where = state.feet[state.swing] if state.touchdown is None else state.touchdown
                push = _flat(state.position - where)
                return Verdict(None, "support", push, (), (state.swing,))
            if previous is not None and previous.swing not in (-1, state.swing):
                # Two feet in the air between the states: a crawl lifts one at a time.
                return Verdict(None, "support", np.zeros(3), (), (previous.swing, state.swing))
        return None

    # ------------------------------------------------------------------------------ IK
    def _ik_failure(self, T: np.ndarray, feet: np.ndarray, ok: np.ndarray) -> Verdict:
        """Which limit the failing legs hit, and where the trunk should go: toward where the
        feet are asked to be, away from where the stance would put them (a foot too far below
        pulls the trunk down, one too high pushes it up, one too far out draws it over)."""
        bad = np.flatnonzero(~ok)
        hips = T[:3, 3] + self._hips @ T[:3, :3].T
        nominal = T[:3, 3] + self._nominal @ T[:3, :3].T
        pushes, kinds = [], []
        for i in bad:
            v = feet[i] - hips[i]
            dist = float(np.linalg.norm(v))
            if dist > 0.92 * self._reach[i]:
                kinds.append("reach")
            elif dist < 0.45 * self._reach[i]:
                kinds.append("knee")
            else:
                kinds.append("hip")
            pushes.append(_unit(feet[i] - nominal[i]))
        kind = max(set(kinds), key=kinds.count)
        return Verdict(None, kind, _unit(np.sum(pushes, axis=0)), (), tuple(int(i) for i in bad))

    def solve(
        self, position: np.ndarray, rotation: np.ndarray, feet: np.ndarray, seed: np.ndarray
    ) -> tuple[np.ndarray, Verdict | None]:
        """Joint angles for the feet, or the IK failure."""
        T = self.trunk_pose(position, rotation)
        joints, ok = self.ws.full_ik(T, feet, np.asarray(seed, dtype=float).reshape(-1))
        if not np.all(ok):
            return joints, self._ik_failure(T, feet, ok)
        return joints, None

    # ----------------------------------------------------------------------- continuity
    def _continuity(
        self, joints: np.ndarray, state: RobotState, previous: RobotState
    ) -> Verdict | None:
        """Planted legs (standing in both states) and a leg landing (against the joints its
        checked swing ended with) move no joint more than `joint_step_max`."""
        ref = np.asarray(previous.joints, dtype=float).reshape(12).copy()
        check = self._standing(state) & self._standing(previous)
        k = previous.swing
        if k >= 0 and k != state.swing and getattr(previous, "landing", None) is not None:
            ref[3 * k : 3 * k + 3] = previous.landing
            check[k] = True
        jump = np.abs(joints - ref).reshape(4, 3).max(axis=1)
        bad = np.flatnonzero(check & (jump > self.joint_step_max))
        if len(bad):
            push = _unit(previous.position - state.position)
            return Verdict(None, "continuity", push, (), tuple(int(i) for i in bad))
        return None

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

    def _collisions(
        self, T: np.ndarray, feet: np.ndarray, joints: np.ndarray, *, flip: bool
    ) -> tuple[np.ndarray, Verdict | None]:
        """(the joints, None) when the robot touches nothing, else the collision; with `flip`
        (a first state, no leg planted yet) a colliding leg may take its other knee branch."""
        robot = self.robot
        contacts = self.ws.collide(self.world, robot.configuration(T, joints))
        if contacts and flip:
            legs = {c.leg for c in contacts if c.leg >= 0}
            if legs and any(self._flip[i] for i in legs):
                flipped = self._flip_knee(T, feet, joints, legs)
                if not np.array_equal(flipped, joints):
                    again = self.ws.collide(self.world, robot.configuration(T, flipped))
                    if not again:
                        joints, contacts = flipped, []
                    elif len(again) < len(contacts):
                        contacts = again
        if contacts:
            push = self._collision_push(T[:3, 3], contacts)
            return joints, Verdict(None, "collision", push, tuple(contacts))
        return joints, None

    # -------------------------------------------------------------------------- balance
    def com(self, T: np.ndarray, joints: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """(3,) the whole-body centre of mass (all links, the URDF's masses) in the world, for
        a trunk pose and joints (or their pinocchio configuration `q`)."""
        if q is None:
            q = self.robot.configuration(T, joints)
        return np.array(pin.centerOfMass(self.robot.model, self.ws.data, q, False))

    def _balance(
        self,
        T: np.ndarray,
        joints: np.ndarray,
        feet: np.ndarray,
        standing: np.ndarray,
        q: np.ndarray | None = None,
    ) -> Verdict | None:
        support = np.asarray(feet)[standing]
        com = self.com(T, joints, q)
        if support_margin(support, com) >= self.margin - 1e-9:
            return None
        move = inward(support, com, self.margin)
        return Verdict(None, "balance", _flat(np.array([move[0], move[1], 0.0])))

    def balanced_position(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        feet: np.ndarray,
        support: np.ndarray,
        seed: np.ndarray,
        margin: float,
    ) -> np.ndarray:
        """The trunk position nearest `position` (moved horizontally) at which the centre of
        mass, with the feet at `feet`, lies `margin` inside the polygon of `support`."""
        p = np.asarray(position, dtype=float).copy()
        seed = np.asarray(seed, dtype=float).reshape(-1)
        for _ in range(3):
            T = self.trunk_pose(p, rotation)
            joints, _ = self.ws.full_ik(T, feet, seed)
            move = inward(support, self.com(T, joints), margin)
            if float(np.linalg.norm(move)) < 5e-4:
                break
            p[:2] += move
            seed = joints
        return p

    def balance_margin(self, state: RobotState, support: np.ndarray) -> float:
        """How far (m) the centre of mass of a solved state lies inside `support`'s polygon."""
        T = self.trunk_pose(state.position, state.rotation)
        return support_margin(support, self.com(T, np.asarray(state.joints).reshape(-1)))

    # --------------------------------------------------------------------------- motion
    def _stance_ik(
        self, T: np.ndarray, feet: np.ndarray, legs: np.ndarray, joints: np.ndarray
    ) -> tuple[np.ndarray, Verdict | None]:
        """`joints` with `legs` re-solved for their feet at trunk pose T, seeded with their
        current values (so they stay on their branch); continuity-checked."""
        out = joints.copy()
        local = (feet - T[:3, 3]) @ T[:3, :3]
        for i in np.flatnonzero(legs):
            q3, ok = self.ws.leg_ik(int(i), local[i], joints[3 * i : 3 * i + 3])
            if not ok:
                ok_mask = np.ones(4, dtype=bool)
                ok_mask[i] = False
                return out, self._ik_failure(T, feet, ok_mask)
            if np.abs(q3 - joints[3 * i : 3 * i + 3]).max() > self.joint_step_max:
                return out, Verdict(None, "continuity", np.zeros(3), (), (int(i),))
            out[3 * i : 3 * i + 3] = q3
        return out, None

    def _motion_collision(
        self, T: np.ndarray, joints: np.ndarray, q: np.ndarray | None = None
    ) -> Verdict | None:
        if q is None:
            q = self.robot.configuration(T, joints)
        if not self.ws.collides(self.world, q):
            return None
        contacts = self.ws.collide(self.world, q)
        if not contacts:
            return None
        return Verdict(None, "motion", self._collision_push(T[:3, 3], contacts), tuple(contacts))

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
        for j in range(1, n):
            u = j / n
            T = interpolate_pose(p0, R0, p1, R1, u)
            loose = ~planted  # not planted in both (none in a crawl): joints interpolated
            q = np.where(np.repeat(loose, 3), (1 - u) * previous.joints.reshape(-1) + u * joints, q)
            q, v = self._stance_ik(T, state.feet, planted, q)
            cfg = self.robot.configuration(T, q)
            if v is None:
                v = self._motion_collision(T, q, cfg)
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
        chain = _Chain(poses, out, new, apex)
        for i, (point, u) in enumerate(zip(pts, levels, strict=True)):
            if u != level:
                level = float(u)
                T = interpolate_pose(p0, R0, p1, R1, level)
                if level >= 1.0:
                    T = self.trunk_pose(p1, R1)
                q, v = self._stance_ik(T, state.feet, stance, q)
                if v is not None:
                    return chain, v
                new[i] = level < 1.0
            local = T[:3, :3].T @ (point - T[:3, 3])
            q3, ok = self.ws.leg_ik(k, local, q[3 * k : 3 * k + 3])
            if not ok:
                feet = np.zeros((4, 3))
                feet[k] = point
                v = self._ik_failure(T, feet, np.arange(4) != k)
                return chain, Verdict(None, "swing", v.push, (), (k,))
            if np.abs(q3 - q[3 * k : 3 * k + 3]).max() > self.joint_step_max:
                return chain, Verdict(None, "continuity", np.zeros(3), (), (k,))
            q[3 * k : 3 * k + 3] = q3
            poses.append(T)
            out[i] = q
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
                return Verdict(None, "swing", push, tuple(contacts), (k,))
            spare -= per_sample
            if chain.new_level[i]:
                v = self._motion_collision(T, q, cfg)
                if v is not None:
                    return v
                spare = -1.0
            if spare < 0.0:
                spare = support_margin(support, self.com(T, q, cfg)) - self.margin
                if spare < -1e-9:
                    return self._balance(T, q, state.feet, stance, cfg)
        return None


def joint_jumps(states) -> np.ndarray:
    """(n-1,) the largest change (rad) of any planted leg's joint between consecutive states
    (a leg planted in both), for reports and tests."""
    out = []
    for a, b in zip(states, states[1:], strict=False):
        planted = StateValidityChecker._standing(a) & StateValidityChecker._standing(b)
        d = np.abs(np.asarray(b.joints) - np.asarray(a.joints)).reshape(4, 3).max(axis=1)
        out.append(float(d[planted].max()) if planted.any() else 0.0)
    return np.asarray(out)


__all__ = ["StateValidityChecker", "Verdict", "joint_jumps"]
