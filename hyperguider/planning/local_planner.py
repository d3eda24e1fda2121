"""The paper's local planner (IV.B): follow the global path in continuous space with the robot's
18-variable state, find invalid states, and turn them into learned weights and replan requests.

One call of `LocalPlanner.run` is one planning iteration: it asks the global planner for a path,
walks it state by state (eqs. 3–5), validates every state (collisions, leg IK, three feet on a
surface), and on failure accumulates the repulsive vector d (eq. 6). When the cell of g_i + d
leaves the cell of g_i the global path is declared invalid around g_i: the action weight of
(g_{i-1} → g_i) and the positional weight of g_i are raised, the local path backs up to
g_{i-1-j}, and a new global plan is requested. The weights it learns are written into the
weight maps it was given; the caller decides whether to keep them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import InvalidPoseError, NoPathError, PlanningCancelled
from ..mapping.actions import action_index
from ..mapping.grid import GridSpec
from ..pose import Pose
from .footholds import SurfaceQuery
from .global_planner import GlobalPlan, GlobalPlanner


@dataclass(frozen=True)
class LocalPlannerParams:
    """Tuning of the local planner; lengths in metres, angles in radians."""

    step_max: float = 0.02
    """δ_p^max: the largest trunk translation between two states."""
    rot_max: float = math.radians(6.0)
    """δ_r^max: the largest trunk rotation between two states."""
    lookahead: int = 3
    """Global cells ahead used to build the heading frame O_g (0 = the paper's g_i alone)."""
    max_pitch: float = math.radians(25.0)
    """Pitch of O_g is clamped to this, so a vertical grid move does not stand the trunk up."""
    swing_trigger: float = 0.015
    """Accumulated hip displacement after which a leg is lifted (the gait rule)."""
    step_lead: float = 0.03
    """A new foothold lands this far ahead of the nominal one along the direction of travel."""
    lift_height: float = 0.04
    """Height of the swing foot above its next foothold."""
    foothold_shifts: tuple[float, ...] = (0.0, -0.04, 0.04, -0.08)
    """Candidate shifts of a foothold along the heading, tried in order until one is flat."""
    edge_margin: float = 0.03
    """A foothold is flat when the surface ± this along the heading is level with it."""
    flat_tolerance: float = 0.01
    """Height difference that still counts as level."""
    repulsion_gain: float = 0.005
    """Scale of d per failed state when there are contacts (eq. 6, N > 0)."""
    drop_gain: float = 0.05
    """d = -k · h_th · drop_gain per failed state when there are no contacts (eq. 6, N = 0)."""
    backup: int = 1
    """j: how many more achieved global poses to back up after an invalidation."""
    action_penalty: float = 2.0
    """Added (in voxel units) to an action weight on top of ‖d‖ per invalidation."""
    position_penalty: float = 1.0
    """Added (in voxel units) to a positional weight on top of ‖d‖ per invalidation."""
    max_attempts: int = 12
    """Failed states at one target after which it is declared invalid even if d stays put."""
    max_requests: int = 400
    """Global plan requests per iteration before the iteration stops as partial."""
    max_states: int = 20000
    """States per iteration before the iteration stops as partial."""
    max_expansions: int | None = 5_000_000
    """A* budget per request."""
    time_budget_s: float | None = 20.0
    """Wall-clock budget of one iteration; past it the iteration stops as partial."""


@dataclass(frozen=True)
class RobotState:
    """One local-path state: the paper's 18 variables plus the feet it implies."""

    position: np.ndarray
    """Trunk position (3,) in world metres."""
    rotation: np.ndarray
    """Trunk orientation as a 3x3 rotation matrix (roll-pitch-yaw via `rpy`)."""
    joints: np.ndarray
    """Leg joint angles (4, 3), legs in the robot's order (FL, FR, RL, RR)."""
    feet: np.ndarray
    """Foot positions (4, 3) in world metres."""
    on_surface: np.ndarray
    """(4,) bool: which feet stand on a surface."""
    swing: int
    """Index of the lifted leg, -1 when all four stand."""

    @property
    def rpy(self) -> np.ndarray:
        return np.asarray(pin.rpy.matrixToRpy(self.rotation))

    def as_vector(self) -> np.ndarray:
        """The 18 variables: position, roll-pitch-yaw, 12 joint angles."""
        return np.concatenate([self.position, self.rpy, self.joints.reshape(-1)])


@dataclass(frozen=True)
class Invalidation:
    """One declared-invalid stretch of global path (what made the planner learn a weight)."""

    cell: tuple[int, int, int]
    """g_i's cell."""
    previous: tuple[int, int, int]
    """g_{i-1}'s cell (the action from it to g_i got the weight)."""
    d: np.ndarray
    """The accumulated repulsive vector at the time."""
    reason: str
    """'collision', 'ik' or 'support'."""


@dataclass
class LocalResult:
    """What one planning iteration produced."""

    states: list[RobotState]
    """The valid local path, start to goal (or as far as it got)."""
    requests: int
    """Global plans requested (the first one included), the paper's request count."""
    reached_goal: bool
    global_plan: GlobalPlan | None
    """The last global plan, the one the final local path follows."""
    invalidations: list[Invalidation] = field(default_factory=list)
    attempts: int = 0
    """States propagated, valid or not."""
    partial_reason: str = ""
    """Why the iteration stopped short of the goal ('' when it reached it)."""
    time_s: float = 0.0


ProgressCallback = Callable[[int, int, int], None]
"""Called as (states so far, requests so far, target index) every few dozen states."""


def _clamp(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def _heading_frame(direction: np.ndarray, fallback: np.ndarray, max_pitch: float) -> np.ndarray:
    """O_g: x along `direction` (pitch clamped), y = k × x, z = x × y, so roll stays zero."""
    horiz = math.hypot(direction[0], direction[1])
    if horiz < 1e-6:
        x = fallback[:, 0].copy()
        x[2] = 0.0
        n = np.linalg.norm(x)
        x = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else x / n
        pitch = 0.0
    else:
        x = np.array([direction[0] / horiz, direction[1] / horiz, 0.0])
        pitch = max(-max_pitch, min(max_pitch, math.atan2(direction[2], horiz)))
    yaw = math.atan2(x[1], x[0])
    return pin.rpy.rpyToMatrix(0.0, -pitch, yaw)


def _yaw_frame(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class LocalPlanner:
    """Paper IV.B over one robot, one collision world and one surface query (not thread-safe:
    give each planning thread its own, the robot workspace inside is per-thread scratch)."""

    def __init__(
        self,
        robot,
        workspace,
        world,
        surface: SurfaceQuery,
        spec: GridSpec,
        params: LocalPlannerParams | None = None,
    ) -> None:
        self.robot = robot
        self.ws = workspace
        self.world = world
        self.surface = surface
        self.spec = spec
        self.params = params or LocalPlannerParams()
        self._hips = np.array([leg.hip_in_trunk for leg in robot.legs], dtype=float)
        self._nominal_feet = np.asarray(robot.nominal_feet_in_trunk, dtype=float)
        self._nominal_q = np.asarray(robot.nominal_joints, dtype=float).reshape(4, 3)
        self._sole = float(getattr(robot, "sole_offset", 0.0))
        h_min, h_max = robot.height_band()
        self.h_th = float(h_max)
        self._max_drop = float(h_max) + 0.15

    # ----------------------------------------------------------------- state construction
    def _trunk_pose(self, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rotation
        T[:3, 3] = position
        return T

    def _footholds(self, position: np.ndarray, rotation: np.ndarray, legs, lead: np.ndarray):
        """Footholds of `legs`: the nominal ones under the trunk (heading only) moved by `lead`,
        dropped onto the surface; NaN z where no surface lies within reach.

        Goes past the paper: a foothold on a step edge puts the shank against the nosing, so
        each foot takes the first of a few candidates along the heading whose patch (± the
        edge margin) is flat."""
        prm = self.params
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        Ryaw = _yaw_frame(yaw)
        legs = list(legs)
        base = position + (Ryaw @ self._nominal_feet[legs].T).T + lead
        hips_z = position[2] + (rotation @ self._hips[legs].T).T[:, 2]
        heading = Ryaw[:, 0]
        shifts = np.asarray(prm.foothold_shifts)  # (C,)
        probe = np.array([0.0, -prm.edge_margin, prm.edge_margin])  # (3,)
        # (legs, C, 3 probes, 3): every probe point of every candidate of every leg.
        pts = (
            base[:, None, None, :]
            + (shifts[None, :, None] + probe[None, None, :])[..., None] * heading
        )
        pts[..., 2] = hips_z[:, None, None] + 0.02
        z = self.surface.height_below(pts.reshape(-1, 3), self._max_drop).reshape(pts.shape[:3])
        with np.errstate(invalid="ignore"):
            flat = np.all(np.isfinite(z), axis=2) & (np.ptp(z, axis=2) < prm.flat_tolerance)
        out = base.copy()
        for k in range(len(legs)):
            c = int(np.argmax(flat[k])) if flat[k].any() else 0
            out[k, :2] = pts[k, c, 0, :2]
            # The foot frame sits `sole` above the ground it touches.
            out[k, 2] = z[k, c, 0] + self._sole
        return out

    def initial_state(self, start: Pose) -> RobotState:
        """The robot standing at the start pose with its nominal footprint on the surface."""
        p = start.xyz
        where = f"start {tuple(np.round(p, 3).tolist())}"
        R = _yaw_frame(start.yaw)
        feet = self._footholds(p, R, range(4), np.zeros(3))
        on = np.isfinite(feet[:, 2])
        if on.sum() < 3:
            raise InvalidPoseError(f"{where}: fewer than three feet find ground below them")
        hips_z = p[2] + (R @ self._hips.T).T[:, 2]
        feet[~on, 2] = hips_z[~on] - self.robot.standing_height
        joints, ok = self.ws.full_ik(self._trunk_pose(p, R), feet, self._nominal_q.reshape(-1))
        if not np.all(ok):
            raise InvalidPoseError(
                f"{where}: the legs cannot reach the ground from there "
                f"(trunk height band {self.robot.height_band()[0]:.2f}..{self.h_th:.2f} m)"
            )
        q = self.robot.configuration(self._trunk_pose(p, R), joints)
        if self.ws.collides(self.world, q):
            raise InvalidPoseError(f"{where}: the robot collides there")
        return RobotState(p, R, np.asarray(joints).reshape(4, 3), feet, on, -1)

    # ----------------------------------------------------------------- one propagation step
    def propagate(
        self, s: RobotState, target: np.ndarray, frame: np.ndarray, acc: np.ndarray
    ) -> tuple[RobotState, np.ndarray, np.ndarray, float, float]:
        """s_{i+1} from s_i toward `target` and orientation `frame` (eqs. 3–5), with the gait.

        Returns the candidate, the new accumulators, the trunk step, ‖δp‖ and ‖δr‖ unclamped.
        """
        prm = self.params
        dp = target - s.position
        dr = pin.log3(s.rotation.T @ frame)
        dp_hat = _clamp(dp, prm.step_max)
        dr_hat = _clamp(dr, prm.rot_max)
        R = s.rotation @ pin.exp3(dr_hat)
        p = s.position + dp_hat
        old_hips = s.position + (s.rotation @ self._hips.T).T
        new_hips = p + (R @ self._hips.T).T
        acc = acc + np.linalg.norm(new_hips - old_hips, axis=1)

        feet = s.feet.copy()
        on = s.on_surface.copy()
        horiz = np.array([dp_hat[0], dp_hat[1], 0.0])
        hn = np.linalg.norm(horiz)
        lead = horiz / hn * prm.step_lead if hn > 1e-9 else np.zeros(3)
        swing = int(np.argmax(acc))
        if acc[swing] < prm.swing_trigger:
            swing = -1
        # The leg that was lifted lands on its foothold unless it keeps swinging.
        land = [leg for leg in ([s.swing] if s.swing >= 0 else []) if leg != swing]
        # A foot that found no surface earlier tries again whenever it is not the swing leg.
        land += [leg for leg in np.flatnonzero(~on) if leg != swing and leg not in land]
        moving = land + ([swing] if swing >= 0 else [])
        if moving:
            hold = self._footholds(p, R, moving, lead)
            found = np.isfinite(hold[:, 2])
            # No surface in reach: the foot hangs at standing height below its hip.
            hang = new_hips[moving, 2] - self.robot.standing_height
            hold[:, 2] = np.where(found, hold[:, 2], hang)
            feet[moving] = hold
            on[land] = found[: len(land)]
            if swing >= 0:
                # Lifted above its next foothold; it lands there in a later state.
                if found[-1]:
                    feet[swing, 2] += prm.lift_height
                on[swing] = False
            # Landed legs and the newly lifted one (its foothold lies under the new hip)
            # accumulate afresh.
            acc[moving] = 0.0
        cand = RobotState(p, R, s.joints, feet, on, swing)
        return cand, acc, dp_hat, float(np.linalg.norm(dp)), float(np.linalg.norm(dr))

    def validate(self, cand: RobotState) -> tuple[RobotState | None, np.ndarray, str]:
        """Check a candidate (paper IV.B): at least three feet on a surface, every leg's IK
        solvable, no collision. Returns (the state with its joint angles, 0, "") when valid,
        else (None, the repulsive step d of eq. 6, "support" | "ik" | "collision")."""
        prm = self.params
        T = self._trunk_pose(cand.position, cand.rotation)
        down = np.array([0.0, 0.0, -self.h_th * prm.drop_gain])
        if cand.on_surface.sum() < 3:
            return None, down, "support"
        joints, ok = self.ws.full_ik(T, cand.feet, cand.joints.reshape(-1))
        if not np.all(ok):
            return None, down, "ik"
        q = self.robot.configuration(T, joints)
        contacts = self.ws.collide(self.world, q)
        if contacts:
            terms = []
            for c in contacts:
                away = cand.position - np.asarray(c.point, dtype=float)
                n = np.linalg.norm(away)
                away = away / n if n > 1e-9 else np.zeros(3)
                terms.append(away + np.asarray(c.normal, dtype=float))
            d = prm.repulsion_gain * np.mean(terms, axis=0)
            return None, d, "collision"
        state = RobotState(
            cand.position,
            cand.rotation,
            np.asarray(joints).reshape(4, 3),
            cand.feet,
            cand.on_surface,
            cand.swing,
        )
        return state, np.zeros(3), ""

    # ----------------------------------------------------------------- one iteration
    def run(
        self,
        start: Pose,
        goal: Pose,
        planner: GlobalPlanner,
        targets: Sequence[tuple[int, int, int]],
        start_cell: tuple[int, int, int],
        position_weights,
        action_weights,
        *,
        cancel: np.ndarray | None = None,
        progress: ProgressCallback | None = None,
        on_global_plan: Callable[[GlobalPlan], None] | None = None,
    ) -> LocalResult:
        """One iteration: global plan, then walk it; learns into the given weight maps."""
        t0 = time.perf_counter()
        prm = self.params
        spec = self.spec

        def request(cell, segment) -> GlobalPlan:
            plan = planner.plan(
                cell,
                targets,
                first_segment=segment,
                action_weights=action_weights,
                position_weights=position_weights,
                max_expansions=prm.max_expansions,
                cancel=cancel,
            )
            if on_global_plan is not None:
                on_global_plan(plan)
            return plan

        s0 = self.initial_state(start)
        plan = request(start_cell, 0)
        requests = 1
        states: list[RobotState] = [s0]
        # achieved[m] = (cell, waypoint segment, index into states) of the m-th reached g_i.
        achieved: list[tuple[tuple[int, int, int], int, int]] = [
            (tuple(int(v) for v in start_cell), 0, 0)
        ]
        centres = spec.index_to_world(plan.cells)
        i = 1 if len(plan.cells) > 1 else 0
        d = np.zeros(3)
        acc = np.zeros(4)
        fails = 0
        invalidations: list[Invalidation] = []
        attempts = 0
        reason = ""
        last_reason = ""
        final_reached = False
        goal_R = _yaw_frame(goal.yaw)
        n_cells = len(plan.cells)

        while True:
            if cancel is not None and cancel[0]:
                raise PlanningCancelled("cancelled")
            if attempts >= prm.max_states or len(states) >= prm.max_states:
                reason = f"stopped after {attempts} propagated states (max_states)"
                break
            if prm.time_budget_s is not None and time.perf_counter() - t0 > prm.time_budget_s:
                reason = f"stopped after the iteration's {prm.time_budget_s:g} s time budget"
                break
            last = i >= n_cells - 1
            g = goal.xyz if last and not plan.partial else centres[i]
            target = g + d
            s = states[-1]
            if last and np.linalg.norm(target - s.position) < 2 * prm.step_max:
                frame = goal_R if not plan.partial else s.rotation
            else:
                ahead = centres[min(i + prm.lookahead, n_cells - 1)]
                if last and not plan.partial:
                    ahead = goal.xyz
                frame = _heading_frame(ahead + d - s.position, s.rotation, prm.max_pitch)
            cand, new_acc, _, dp_norm, dr_norm = self.propagate(s, target, frame, acc)
            attempts += 1
            valid, d_step, why = self.validate(cand)
            if valid is not None:
                states.append(valid)
                acc = new_acc
                fails = 0
                if progress is not None and len(states) % 32 == 0:
                    progress(len(states), requests, i)
                reached = dp_norm < prm.step_max
                if last:
                    if reached and dr_norm < prm.rot_max:
                        final_reached = not plan.partial
                        if plan.partial:
                            reason = "the global search budget ran out before the goal"
                        break
                elif reached:
                    cell = tuple(int(v) for v in plan.cells[i])
                    achieved.append((cell, int(plan.segment[i]), len(states) - 1))
                    i += 1
                    d = np.zeros(3)
                continue

            # Invalid state: accumulate the repulsive vector (eq. 6).
            fails += 1
            last_reason = why
            d = d + d_step
            gi = tuple(int(v) for v in plan.cells[i])
            moved = tuple(int(v) for v in spec.world_to_index(centres[i] + d)) != gi
            if not moved and fails < prm.max_attempts:
                continue

            # The global path is invalid around g_i: learn, back up, request a new plan.
            prev = tuple(int(v) for v in plan.cells[i - 1]) if i > 0 else gi
            vox = spec.voxel_size
            dn = float(np.linalg.norm(d)) / vox
            if prev != gi:
                action_weights.add(
                    (prev, action_index(np.subtract(gi, prev))), prm.action_penalty + dn
                )
            position_weights.add(gi, prm.position_penalty + dn)
            invalidations.append(Invalidation(gi, prev, d.copy(), why))
            if requests >= prm.max_requests:
                reason = f"gave up after {requests} global plan requests (max_requests)"
                break
            back = max(0, len(achieved) - 1 - prm.backup)
            from_cell, segment, state_index = achieved[back]
            del achieved[back + 1 :]
            del states[state_index + 1 :]
            try:
                plan = request(from_cell, segment)
            except NoPathError as exc:
                reason = f"no global path after learning around {gi}: {exc}"
                break
            requests += 1
            centres = spec.index_to_world(plan.cells)
            n_cells = len(plan.cells)
            i = 1 if n_cells > 1 else 0
            d = np.zeros(3)
            acc = np.zeros(4)
            fails = 0

        if not final_reached and not reason:
            reason = f"stopped ({last_reason or 'unknown'})"
        return LocalResult(
            states=states,
            requests=requests,
            reached_goal=final_reached,
            global_plan=plan,
            invalidations=invalidations,
            attempts=attempts,
            partial_reason="" if final_reached else reason,
            time_s=time.perf_counter() - t0,
        )


def path_length(states: Sequence[RobotState]) -> float:
    """Trunk path length in metres (the paper counts states; this is the metric distance)."""
    if len(states) < 2:
        return 0.0
    p = np.array([s.position for s in states])
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


__all__ = [
    "Invalidation",
    "LocalPlanner",
    "LocalPlannerParams",
    "LocalResult",
    "RobotState",
    "path_length",
]
