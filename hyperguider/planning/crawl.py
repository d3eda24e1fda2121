"""The quasi-static crawl (issue 20, `LocalPlannerParams.gait = "crawl"`): the local
planner's propagation step when the centre of mass must stay over the standing feet. Body
shifts with all four feet down move the trunk until the centre of mass lies inside the
triangle of the three feet that stay; then one leg swings; then it touches down with the
trunk still. `validity.StateValidityChecker.check_crawl` checks these states and the motion
between them. A mixin of `LocalPlanner`, whose terrain, checker and parameters it uses."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from .local_types import RobotState

_CRAWL_NEXT = (3, 2, 0, 1)
"""The leg after each one (FL, FR, RL, RR) in the crawl order RL → FL → RR → FR → RL."""


def _clamp(v: np.ndarray, limit: float) -> np.ndarray:
    """`v` shortened to at most `limit` long."""
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def _sole_is_fixed(robot, data: pin.Data, gdata: pin.GeometryData) -> bool:
    """Whether every foot's contact element reaches the same depth below its foot point
    however the shank tilts (a ball centred on the foot point): then `sole_offset` is exact."""
    T, joints = robot.split_configuration(robot.nominal_q)
    base = robot.sole_drops(np.asarray(robot.nominal_q), data, gdata)
    for bend in (-0.5, 0.5):
        q = np.asarray(joints, dtype=float).reshape(4, 3).copy()
        q[:, 1] += bend
        drops = robot.sole_drops(robot.configuration(T, q.reshape(-1)), data, gdata)
        if np.abs(drops - base).max() > 1e-4:
            return False
    return True


class CrawlGait:
    """The crawl's propagation (see the module's docs), and the trunk's step (`_advance`) the
    paper's gait shares."""

    def _propagate_crawl(
        self, s: RobotState, target: np.ndarray, frame: np.ndarray, acc: np.ndarray
    ) -> tuple[RobotState, np.ndarray, float, float]:
        """s_{i+1} from s_i toward `target` and orientation `frame` (eqs. 3–5), crawling.

        The gait is a quasi-static crawl: the leg to lift is the paper's (the largest
        accumulated hip displacement); before it lifts, body-shift states with all four feet
        down move the trunk until the centre of mass lies inside the triangle of the three
        feet that stay (`_step`); the swing state shows the foot at its apex; the touch-down
        state puts it down with the trunk held still.

        Returns the candidate (joints not yet solved: the previous state's, as the seed), the
        new accumulators, ‖δp‖ and ‖δr‖ unclamped."""
        dp = target - s.position
        dr = pin.log3(s.rotation.T @ frame)
        dp_norm, dr_norm = float(np.linalg.norm(dp)), float(np.linalg.norm(dr))
        if s.swing >= 0:
            return self._touch_down(s), acc.copy(), dp_norm, dr_norm
        p, R, _, acc, lead = self._advance(s, dp, dr, acc)
        p = self._within_stride(s, p, R)
        leg = s.next_swing if s.next_swing >= 0 else self._gait_leg(acc)
        if leg < 0:
            cand = RobotState(p, R, s.joints, s.feet.copy(), s.on_surface.copy(), -1)
            return cand, acc, dp_norm, dr_norm
        cand = self._step(s, p, R, leg, lead)
        if cand.swing >= 0:
            acc[leg] = 0.0
        return cand, acc, dp_norm, dr_norm

    def _advance(
        self, s: RobotState, dp: np.ndarray, dr: np.ndarray, acc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Eqs. 3–5 for either gait: the clamped next trunk pose (p, R), the hips there, the
        accumulated hip displacements and the foothold lead along the direction of travel."""
        prm = self.params
        dp_hat = _clamp(dp, prm.step_max)
        R = s.rotation @ pin.exp3(_clamp(dr, prm.rot_max))
        p = s.position + dp_hat
        old_hips = s.position + (s.rotation @ self._hips.T).T
        new_hips = p + (R @ self._hips.T).T
        acc = acc + np.linalg.norm(new_hips - old_hips, axis=1)
        horiz = np.array([dp_hat[0], dp_hat[1], 0.0])
        hn = np.linalg.norm(horiz)
        lead = horiz / hn * prm.step_lead if hn > 1e-9 else np.zeros(3)
        return p, R, new_hips, acc, lead

    def _within_stride(self, s: RobotState, p: np.ndarray, R: np.ndarray) -> np.ndarray:
        """The stride rule: the trunk's next position `p`, or a shorter step toward it (a
        half, a quarter, none of it), so that every standing foot could still be reached with
        the foot `stride_margin` farther behind it along the step. A foot lags farther behind
        its hip with every step the trunk takes until its leg swings; a leg whose knee cannot
        straighten far (go2's calf stops at -0.84 rad) runs out of reach before its turn
        comes. The body shifts that follow still move the centre of mass sideways, and the
        leg that is due swings, so the walk goes on."""
        margin = self.params.stride_margin
        step = p - s.position
        flat = np.array([step[0], step[1], 0.0])
        n = float(np.linalg.norm(flat))
        if margin <= 0 or n < 1e-9:
            return p
        standing = np.flatnonzero(self.checker._standing(s))
        behind = s.feet[standing] - margin * flat / n
        seed = np.asarray(s.joints, dtype=float).reshape(4, 3)
        for frac in (1.0, 0.5, 0.25):
            q = s.position + frac * step
            local = (behind - q) @ R
            if all(self.ws.leg_ik(int(i), local[k], seed[i])[1] for k, i in enumerate(standing)):
                return q
        return s.position + np.array([0.0, 0.0, step[2]])

    def _gait_leg(self, acc: np.ndarray) -> int:
        """The paper's gait rule: the leg with the largest accumulated hip displacement, once
        past the trigger (-1 before). Legs within `gait_tie` of the largest count as tied (on
        a straight walk all hips move alike) and the tie goes to the next leg in the crawl
        order after the one lifted last (the smallest accumulator), hind-left, fore-left,
        hind-right, fore-right: two consecutive swings on one side need no body shift
        across the robot between them."""
        prm = self.params
        top = float(np.max(acc))
        if top < prm.swing_trigger:
            return -1
        tied = acc >= top - prm.gait_tie
        k = int(np.argmin(acc))
        for _ in range(4):
            k = _CRAWL_NEXT[k]
            if tied[k]:
                return k
        return int(np.argmax(acc))

    def _touch_down(self, s: RobotState) -> RobotState:
        """The state after a swing: the foot on its touch-down, the trunk where it was, the
        leg's joints where its checked swing ended."""
        feet = s.feet.copy()
        on = s.on_surface.copy()
        feet[s.swing] = s.touchdown
        on[s.swing] = s.touchdown_on
        joints = np.asarray(s.joints, dtype=float).copy()
        if s.landing is not None:
            joints[s.swing] = s.landing
        return RobotState(s.position, s.rotation, joints, feet, on, -1)

    def _step(
        self, s: RobotState, p: np.ndarray, R: np.ndarray, leg: int, lead: np.ndarray
    ) -> RobotState:
        """Leg `leg` is due: the swing state when the centre of mass already lies inside the
        triangle of the other three feet and stays there with the trunk at its next pose
        (within one step), else a body-shift state toward such a pose."""
        prm = self.params
        checker = self.checker
        support = np.delete(s.feet, leg, axis=0)
        deep = checker.margin + prm.balance_slack
        seed = np.asarray(s.joints).reshape(-1)
        if checker.balance_margin(s, support) >= checker.margin:
            swing = self._swing_state(s, p, R, leg, lead)
            there = checker.balanced_position(p, R, swing.feet, support, seed, deep)
            move = there - s.position
            if float(np.linalg.norm(move)) <= prm.step_max + 1e-9:
                return replace(swing, position=self._reachable(there, R, swing.feet, seed))
        else:
            # A shift keeps `shift_advance` of the step along the path (see its docs).
            here = s.position + prm.shift_advance * (p - s.position)
            here[2] = p[2]
            there = checker.balanced_position(here, R, s.feet, support, seed, deep)
            move = there - s.position
        if float(np.linalg.norm(move)) < 1e-4:
            # Nowhere to shift to: lift anyway and let the checker say why it fails.
            return self._swing_state(s, p, R, leg, lead)
        shifted = self._reachable(s.position + _clamp(move, prm.step_max), R, s.feet, seed)
        return RobotState(
            shifted, R, s.joints, s.feet.copy(), s.on_surface.copy(), -1, next_swing=leg
        )

    def _reachable(
        self, position: np.ndarray, R: np.ndarray, feet: np.ndarray, seed: np.ndarray
    ) -> np.ndarray:
        """`position`, or up to 2 cm lower where the legs reach the feet only then: a body
        shift moves the trunk away from some feet, and a leg whose knee cannot straighten
        further (go2's) reaches them from lower down."""
        T = self.checker.trunk_pose(position, R)
        for dz in (0.0, -0.005, -0.01, -0.015, -0.02):
            T[2, 3] = position[2] + dz
            if self.ws.full_ik(T, feet, seed)[1].all():
                return T[:3, 3].copy()
        return position

    def _on_sole(
        self, p: np.ndarray, R: np.ndarray, leg: int, touchdown: np.ndarray, joints: np.ndarray
    ) -> np.ndarray:
        """`touchdown` raised or lowered so that the foot's contact element, not the nominal
        `sole_offset` above the ground, meets the ground with the leg as IK puts it there:
        where the foot point is not the centre of a round foot (ANYmal's lies 2.3 cm below
        it), the sole's reach below the foot point changes with the shank's tilt, and a
        tilted shank sank such a foot up to 6.6 mm into the tread (issue 20)."""
        robot = self.robot
        gdata = getattr(self, "_sole_gdata", None)
        if gdata is None:
            gdata = self._sole_gdata = pin.GeometryData(robot.geometry)
            self._sole_fixed = _sole_is_fixed(robot, self.ws.data, gdata)
        if self._sole_fixed:
            return touchdown
        ground = touchdown[2] - self._sole
        out = touchdown.copy()
        T = self.checker.trunk_pose(p, R)
        q = np.asarray(joints, dtype=float).reshape(12).copy()
        for _ in range(2):
            q3, ok = self.ws.leg_ik(leg, R.T @ (out - p), q[3 * leg : 3 * leg + 3])
            if not ok:
                break
            q[3 * leg : 3 * leg + 3] = q3
            drop = robot.sole_drops(robot.configuration(T, q), self.ws.data, gdata)[leg]
            z = ground + drop
            if abs(z - out[2]) < 2e-4:
                break
            out[2] = z
        return out

    def _stride_lead(
        self, s: RobotState, p: np.ndarray, R: np.ndarray, leg: int, lead: np.ndarray
    ) -> np.ndarray:
        """The foothold's extra lead (`min_stride`): enough that the nominal foothold (under
        the hip of the trunk at (p, R), `lead` ahead) lies at least `min_stride` times the
        standing height ahead of where the foot stands, along the direction of travel."""
        share = self.params.min_stride
        n = float(np.linalg.norm(lead))
        if share <= 0 or n < 1e-9:
            return np.zeros(3)
        ahead = lead / n
        base = p + R @ (self._hips[leg] + self.terrain.offsets[leg]) + lead
        short = share * self.robot.standing_height - float((base - s.feet[leg]) @ ahead)
        return ahead * max(short, 0.0)

    def _swing_state(
        self, s: RobotState, p: np.ndarray, R: np.ndarray, leg: int, lead: np.ndarray
    ) -> RobotState:
        """Leg `leg` lifted from `s` toward its foothold, the trunk at (p, R), the foot shown
        at the swing's apex."""
        prm = self.params
        lead = lead + self._stride_lead(s, p, R, leg, lead)
        touchdown = self._touchdown(p, R, leg, lead, s.joints)
        touchdown_on = bool(np.isfinite(touchdown[2]))
        if not touchdown_on:
            hip = p + R @ self._hips[leg]
            touchdown[2] = hip[2] - self.robot.standing_height
        else:
            touchdown = self._on_sole(p, R, leg, touchdown, s.joints)
        _, apex = self.terrain.swing_arc(s.feet[leg], touchdown, prm.swing_clearance, self._sole, 1)
        feet = s.feet.copy()
        feet[leg] = apex
        on = s.on_surface.copy()
        on[leg] = False
        return RobotState(p, R, s.joints, feet, on, leg, touchdown, touchdown_on)


__all__ = ["CrawlGait"]
