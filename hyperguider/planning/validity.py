"""Is a local-planner state one a real robot could take, and can it get there from the state
before? (OMPL's state validity checker, with a motion validator.)

A state is valid when (paper IV.B) at least three feet stand on a surface, every leg's IK
resolves within the joint limits, and nothing collides — here made strict enough for plans
that go to a robot. The crawl's rules, in the order `check_crawl` runs them (each a method,
so a rule is one call to add):

- support (`_support`): every foot that is not swinging stands on a surface (a foot with no
  ground under it fails the state, it never hangs), a planted foot stays where it stood in
  the state before (it never slides), a swing lands on a surface, and a swing starts only
  from a state with all four feet down;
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
- the motion from the previous state (`_motion`, `_swing_samples`, in `validity_motion`):
  configurations interpolated between the two (`motion`), no robot point moving more than
  `spacing` between two of them, each checked for IK, continuity, collisions and balance.

Every state also gets the strict-contact rules (issue 20): a standing foot's sole may touch
only the level ground in its foot patch, so a foot in a riser or a wall fails as 'foot'
(`robot.sole`), and no leg may touch another leg or the trunk ('self_collision',
`robot.self_collision`), in the state and along the swing.

All of the above is the crawl (`LocalPlannerParams.gait = "crawl"`). The default, the paper's
gait, is checked by `check`: support (three feet on a surface), IK, collisions (with
the knee flip), the strict-contact rules, and the swing leg along the swing path the planner
samples, with the trunk held at the state's pose; no balance, continuity or motion rules.

A failure says which rule failed and, for IK, which limit, so the planner can push the
trunk the way that helps (`Verdict.push`)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..robot import CollisionWorld, Contact, RobotWorkspace
from ..robot.sole import MAX_STANCE_SOLE_DEPTH
from .balance import inward, stance_margin, support_margin
from .reasons import Reason
from .validity_motion import MotionRules, Verdict, _flat, _unit

if TYPE_CHECKING:
    from .local_types import RobotState

DEFAULT_MARGIN = 0.02
"""Balance margin (m) before scaling with the stance (`balance.stance_margin`)."""
DEFAULT_JOINT_STEP = 0.3
"""Largest change (rad) of any joint of a planted leg between two checked configurations."""
SLIP_TOLERANCE = 1e-6
"""A planted foot moving more than this (m) between two states slides: the state fails."""
DEFAULT_SPACING = 0.01
"""Largest move (m) of any robot point between two checked configurations of a motion."""


class StateValidityChecker(MotionRules):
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
        clearance: float = 0.0,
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
        self.clearance = float(clearance)
        """(Crawl.) The legs' shapes other than the soles keep this far (m) from the world."""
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
        # Load the compiled balance kernels now (from numba's cache, ~50 ms each a process),
        # not in the first plan's first check. `inward` runs `_margin`, `_hull`, `_inward`.
        inward(self._nominal, np.zeros(3), self.margin)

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
    def check_crawl(self, state: RobotState, previous: RobotState | None = None) -> Verdict:
        """The crawl's checks: validate `state`, and, given the state before it, the motion
        from there. A self-collision, which has no contact with the scene to push away from,
        pushes the trunk back over the middle of its standing feet: a body shift or a lagging
        foot folded a leg against the trunk (laikago's hind thighs)."""
        v = self._check_crawl(state, previous)
        if v.reason == Reason.SELF_COLLISION and not v.push.any():
            feet = np.asarray(state.feet)[self._standing(state)]
            if len(feet):
                centre = feet.mean(axis=0)
                v = replace(v, push=_flat(centre - np.asarray(state.position)))
        return v

    def _check_crawl(self, state: RobotState, previous: RobotState | None) -> Verdict:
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
        standing = self._standing(state)
        joints, v, cfg = self._collisions(
            T, state.feet, joints, standing, flip=previous is None, sole_depth=MAX_STANCE_SOLE_DEPTH
        )
        if v is None:
            v = self._near(T, joints, cfg)
        if v is not None:
            return v
        v = self._balance(T, joints, state.feet, standing, cfg)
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
            return Verdict(None, Reason.SUPPORT, np.array([0.0, 0.0, -1.0]))
        hanging = np.flatnonzero(stance & ~on)
        if len(hanging):  # a foot with no ground under it: move the trunk away from there
            i = int(hanging[0])
            return Verdict(None, Reason.SUPPORT, _flat(state.position - state.feet[i]), (), (i,))
        if previous is not None:
            # A planted foot (standing in both states) stays where it stands: it never slides.
            planted = self._standing(state) & self._standing(previous)
            moved = np.linalg.norm(np.asarray(state.feet) - previous.feet, axis=1) > SLIP_TOLERANCE
            slid = np.flatnonzero(planted & moved)
            if len(slid):
                return Verdict(None, Reason.SUPPORT, np.zeros(3), (), tuple(int(i) for i in slid))
        if state.swing >= 0:
            if state.touchdown is None or not state.touchdown_on:
                where = state.feet[state.swing] if state.touchdown is None else state.touchdown
                push = _flat(state.position - where)
                return Verdict(None, Reason.SUPPORT, push, (), (state.swing,))
            if previous is not None and previous.swing not in (-1, state.swing):
                # Two feet in the air between the states: a crawl lifts one at a time.
                return Verdict(None, Reason.SUPPORT, np.zeros(3), (), (previous.swing, state.swing))
        return None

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
            return Verdict(None, Reason.CONTINUITY, push, (), tuple(int(i) for i in bad))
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
        self,
        T: np.ndarray,
        feet: np.ndarray,
        joints: np.ndarray,
        standing: np.ndarray,
        *,
        flip: bool,
        sole_depth: float | None = None,
    ) -> tuple[np.ndarray, Verdict | None, np.ndarray]:
        """(the joints, None, their pinocchio configuration) when the robot touches nothing,
        else the collision; with `flip` (a first state, no leg planted yet) a colliding leg
        may take its other knee branch; a planted sole deeper than `sole_depth` in the ground
        is a collision (the crawl's)."""
        robot = self.robot
        cfg = robot.configuration(T, joints)
        contacts = self.ws.collide(self.world, cfg, standing=standing, sole_depth=sole_depth)
        if contacts and flip:
            legs = {c.leg for c in contacts if c.leg >= 0}
            if legs and any(self._flip[i] for i in legs):
                flipped = self._flip_knee(T, feet, joints, legs)
                if not np.array_equal(flipped, joints):
                    cfg = robot.configuration(T, flipped)
                    again = self.ws.collide(
                        self.world, cfg, standing=standing, sole_depth=sole_depth
                    )
                    if not again:
                        joints, contacts = flipped, []
                    elif len(again) < len(contacts):
                        contacts = again
        if contacts:
            # Strict feet (issue 20): a foot against a riser or wall is its own reason.
            feet_only = all(c.foot and c.obstacle is None for c in contacts)
            reason = Reason.FOOT if feet_only else Reason.COLLISION
            push = self._collision_push(T[:3, 3], contacts)
            return joints, Verdict(None, reason, push, tuple(contacts)), cfg
        # Self-collision (issue 20): legs against legs and the trunk, less the SRDF's pairs.
        # `cfg` is the configuration of `joints` here (a flip that cleared set both).
        mine = self.ws.self_collisions(cfg)
        if mine:
            legs = tuple(sorted({i for c in mine for i in c.legs if i >= 0}))
            return joints, Verdict(None, Reason.SELF_COLLISION, np.zeros(3), (), legs), cfg
        return joints, None, cfg

    # ------------------------------------------------------------------- the paper's gait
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
        """The default gait's checks of one state (see the module's docs); `swing_path`
        (n, 3): the swing foot's way to its touch-down, checked for IK, collisions and
        self-collision with the trunk at this state's pose."""
        on = np.asarray(on_surface, dtype=bool)
        if int(np.count_nonzero(on)) < 3:
            return Verdict(None, Reason.SUPPORT, np.array([0.0, 0.0, -1.0]))
        joints, v = self.solve(position, rotation, feet, np.asarray(seed, dtype=float))
        if v is not None:
            return v
        T = self.trunk_pose(position, rotation)
        joints, v, _ = self._collisions(T, feet, joints, on, flip=True)
        if v is not None:
            return v
        if swing >= 0 and swing_path is not None and len(swing_path):
            v = self._check_swing(T, joints, swing, swing_path)
            if v is not None:
                return v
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
            cfg = robot.configuration(T, j)
            contacts = self.ws.collide_leg(self.world, cfg, leg)
            if contacts:
                push = self._collision_push(T[:3, 3], contacts)
                return Verdict(None, Reason.SWING, push, tuple(contacts), (leg,))
            if self.ws.self_collisions(cfg):  # issue 20
                return Verdict(None, Reason.SELF_COLLISION, np.zeros(3), (), (leg,))
        return None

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
        return Verdict(None, Reason.BALANCE, _flat(np.array([move[0], move[1], 0.0])))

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


__all__ = ["StateValidityChecker", "Verdict"]
