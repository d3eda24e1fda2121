"""The paper's local planner (IV.B): follow the global path in continuous space with the robot's
18-variable state, find invalid states, and turn them into learned weights and replan requests.

One call of `LocalPlanner.run` is one planning iteration: it asks the global planner for a path,
walks it state by state (eqs. 3–5), validates every state (`validity`), and on failure
accumulates the repulsive vector d (eq. 6). When d can no longer be absorbed around g_i the
global path is declared invalid there: the action weight of (g_{i-1} → g_i) and the positional
weight of g_i are raised, the local path backs up to g_{i-1-j}, and a new global plan is
requested. The weights it learns are written into the weight maps it was given; the caller
decides whether to keep them. What the walk changes lives in `_walk.Walk`, the learning rule in
`learning_rule.LearningRule`, so that `solve` reads as the paper's loop.

Where this goes past the paper (each measured in docs/benchmarks.md, and `paper_rules=True`
restores the paper's choices for comparison):
- the trunk's height and tilt follow the ground under the hips, footholds lie under the hips
  (`terrain`), and the swing leg is checked along its swing (`validity`);
- d's gains are fractions of the voxel size, and its direction follows the failed rule
  (reach, knee, hip, collision, support);
- d keeps going while g_i + d stays in a standable cell, rather than stopping at g_i's border;
- a collision weights every standable cell whose body envelope holds the contact point, not
  only g_i, and positional weights are costs of entering a cell (eq. 1 adds them to the
  heuristic, which lets A* slide one voxel per replan along an obstacle);
- the back-up j grows when the same cell fails again.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np
import pinocchio as pin

from ..errors import InvalidPoseError, NoPathError
from ..mapping.grid import GridSpec
from ..pose import Pose
from ._start import start_refused
from ._walk import Walk, accepted, repulsion
from .blocked import blocked_result
from .crawl import CrawlGait
from .footholds import SurfaceQuery
from .global_planner import GlobalPlan, GlobalPlanner
from .heading_astar import BodyBlockedError
from .learning_rule import LearningRule, Probe, RuleMemory
from .local_types import (
    FollowedPath,
    Invalidation,
    LocalPlannerParams,
    LocalResult,
    RobotState,
    path_length,
)
from .problem import PlanningProblem, TerminationCondition
from .reasons import Stop, StopReason
from .terrain import TerrainModel, yaw_frame
from .validity import StateValidityChecker, Verdict

ProgressCallback = Callable[[int, int, int], None]
"""Called as (states so far, requests so far, target index) every few dozen states."""


class LocalPlanner(CrawlGait):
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
        *,
        checker: StateValidityChecker | None = None,
        probe: Probe | None = None,
    ) -> None:
        """`checker`: the state validity checker, built by the caller as OMPL's planners are
        given theirs (None: one on `world` with `params`' tuning); `probe`: what the map
        measures at a failing place, for the learning rule's impassable verdict."""
        self.robot = robot
        self.ws = workspace
        self.world = world
        self.surface = surface
        self.spec = spec
        self.params = params or LocalPlannerParams()
        prm = self.params
        self.checker = checker or validity_checker(robot, workspace, world, prm)
        self._hips = np.array([leg.hip_in_trunk for leg in robot.legs], dtype=float)
        self._sole = float(robot.sole_offset)
        h_min, h_max = robot.height_band()
        self.h_th = float(h_max)
        self.terrain = TerrainModel(
            surface,
            self._hips,
            robot.nominal_feet_in_trunk,
            robot.standing_height,
            float(h_max) + 0.15,
            self.params.terrain_window,
            self.params.max_pitch,
        )
        # (radius, depth below the trunk, height above it) of the body envelope, for spreading
        # what a contact teaches to every cell whose envelope holds it.
        self._envelope = (float(robot.body_half_width), float(h_max), float(robot.trunk_top))
        self.learning = LearningRule(prm, spec, self._envelope, probe)
        """The learning rule (`learning_rule`): weights, back-up and escalation on failure."""

    # ----------------------------------------------------------------- state construction
    def _pose_over_ground(
        self, xy: np.ndarray, z_hint: float, yaw: float
    ) -> tuple[np.ndarray, np.ndarray]:
        got = self.terrain.trunk_pose(xy, z_hint, yaw)
        if got is None:
            return np.array([xy[0], xy[1], z_hint]), yaw_frame(yaw)
        z, R = got
        return np.array([xy[0], xy[1], z]), R

    def _footholds(self, position, rotation, legs, lead) -> np.ndarray:
        prm = self.params
        return self.terrain.footholds(
            position, rotation, list(legs), lead, np.asarray(prm.foothold_shifts),
            prm.edge_margin, prm.flat_tolerance, self._sole,
        )  # fmt: skip

    def initial_state(self, start: Pose) -> RobotState:
        """The robot standing at the start pose over the ground, its feet under its hips."""
        p0 = start.xyz
        where = f"start {tuple(np.round(p0, 3).tolist())}"
        p, R = self._pose_over_ground(p0[:2], p0[2], start.yaw)
        feet = self._footholds(p, R, range(4), np.zeros(3))
        on = np.isfinite(feet[:, 2])
        joints = np.asarray(self.robot.nominal_joints).reshape(4, 3)
        if self.params.gait == "crawl":
            if not on.all():  # the crawl never lets a foot hang
                missing = ", ".join(self.robot.legs[i].name for i in np.flatnonzero(~on))
                raise InvalidPoseError(f"{where}: no ground below the {missing} foot")
            v = self.checker.check_crawl(RobotState(p, R, joints, feet, on, -1))
        else:
            if on.sum() < 3:
                raise InvalidPoseError(f"{where}: fewer than three feet find ground below them")
            hips_z = p[2] + (R @ self._hips.T).T[:, 2]
            feet[~on, 2] = hips_z[~on] - self.robot.standing_height
            v = self.checker.check(p, R, feet, on, joints)
        if not v.valid:
            raise start_refused(where, v, (self.robot.height_band()[0], self.h_th))
        return RobotState(p, R, np.asarray(v.joints).reshape(4, 3), feet, on, -1)

    # ----------------------------------------------------------------- one propagation step
    def propagate(
        self, s: RobotState, target: np.ndarray, frame: np.ndarray, acc: np.ndarray
    ) -> tuple[RobotState, np.ndarray, np.ndarray | None, float, float]:
        """s_{i+1} from s_i toward `target` and orientation `frame` (eqs. 3–5), with the gait
        `params.gait` names: the paper's (here) or the crawl (`crawl.CrawlGait`).

        Returns the candidate (joints not yet solved: the previous state's, as the seed), the
        new accumulators, the swing path to check (or None; the crawl checks the whole swing
        itself), ‖δp‖ and ‖δr‖ unclamped."""
        prm = self.params
        if prm.gait == "crawl":
            cand, acc, dp_norm, dr_norm = self._propagate_crawl(s, target, frame, acc)
            return cand, acc, None, dp_norm, dr_norm
        dp = target - s.position
        dr = pin.log3(s.rotation.T @ frame)
        p, R, new_hips, acc, lead = self._advance(s, dp, dr, acc)
        feet = s.feet.copy()
        on = s.on_surface.copy()
        swing = int(np.argmax(acc))
        if acc[swing] < prm.swing_trigger:
            swing = -1
        # The leg that was lifted lands where its swing was planned to.
        if s.swing >= 0 and s.swing != swing and s.touchdown is not None:
            feet[s.swing] = s.touchdown
            on[s.swing] = s.touchdown_on
            acc[s.swing] = 0.0
        # A foot that found no surface earlier tries again whenever it is not the swing leg.
        retry = [leg for leg in np.flatnonzero(~on) if leg != swing and leg != s.swing]
        if retry:
            hold = self._footholds(p, R, retry, lead)
            found = np.isfinite(hold[:, 2])
            hold[:, 2] = np.where(
                found, hold[:, 2], new_hips[retry, 2] - self.robot.standing_height
            )
            feet[retry] = hold
            on[retry] = found
            acc[retry] = 0.0
        path = None
        touchdown = None
        touchdown_on = False
        if swing >= 0:
            if s.swing == swing and s.touchdown is not None:
                touchdown = s.touchdown  # still swinging toward the same foothold
                touchdown_on = s.touchdown_on
                lift = feet[swing]
            else:
                touchdown = self._touchdown(p, R, swing, lead, s.joints)
                touchdown_on = bool(np.isfinite(touchdown[2]))
                if not touchdown_on:
                    touchdown[2] = new_hips[swing, 2] - self.robot.standing_height
                lift = s.feet[swing]
            path, apex = self.terrain.swing_arc(
                lift, touchdown, prm.swing_clearance, self._sole, prm.swing_samples
            )
            if s.swing != swing:
                feet[swing] = apex
            on[swing] = False
            acc[swing] = 0.0
        cand = RobotState(p, R, s.joints, feet, on, swing, touchdown, touchdown_on)
        return cand, acc, path, float(np.linalg.norm(dp)), float(np.linalg.norm(dr))

    def _touchdown(
        self, p: np.ndarray, R: np.ndarray, leg: int, lead: np.ndarray, joints: np.ndarray
    ) -> np.ndarray:
        """The swing leg's foothold: the first level candidate where the leg, standing there
        with the trunk at (p, R), reaches and touches nothing (a shank against a riser or
        nosing); else the first level one; else the unshifted one."""
        prm = self.params
        cand, flat = self.terrain.foothold_candidates(
            p, R, [leg], lead, np.asarray(prm.foothold_shifts), prm.edge_margin,
            prm.flat_tolerance, self._sole,
        )  # fmt: skip
        cand, flat = cand[0], flat[0]
        order = [k for k in range(len(cand)) if flat[k]]
        if not order:
            return cand[0].copy()
        T = self.checker.trunk_pose(p, R)
        seed = np.asarray(joints, dtype=float).reshape(-1).copy()
        local = (cand - p) @ R
        for k in order:
            q3, ok = self.ws.leg_ik(leg, local[k], seed[3 * leg : 3 * leg + 3])
            if not ok:
                continue
            seed[3 * leg : 3 * leg + 3] = q3
            q = self.robot.configuration(T, seed)
            if not self.ws.collide_leg(self.world, q, leg, standing=True):
                return cand[k].copy()
        return cand[order[0]].copy()

    def check(
        self,
        cand: RobotState,
        swing_path: np.ndarray | None = None,
        *,
        previous: RobotState | None = None,
    ) -> Verdict:
        """The validity checker's verdict on a candidate (see `validity`): with the crawl, on
        the motion to it from `previous` too; with the paper's gait, on the swing path
        `propagate` sampled."""
        if self.params.gait == "crawl":
            return self.checker.check_crawl(cand, previous)
        return self.checker.check(
            cand.position, cand.rotation, cand.feet, cand.on_surface, cand.joints,
            cand.swing, swing_path,
        )  # fmt: skip

    def validate(
        self, cand: RobotState, previous: RobotState | None = None
    ) -> tuple[RobotState | None, np.ndarray, str]:
        """(the state with solved joints, 0, '') when valid, else (None, the repulsive step d
        of eq. 6 for this failure, the failed rule)."""
        v = self.check(cand, previous=previous)
        if v.valid:
            return accepted(cand, v), np.zeros(3), ""
        return None, self._repulsion(v), v.reason

    def _repulsion(self, v: Verdict) -> np.ndarray:
        """One failed state's contribution to d (eq. 6)."""
        return repulsion(v, self.params, self.spec.voxel_size, self.h_th)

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
        prm = self.params
        problem = PlanningProblem(
            start, goal, tuple(start_cell), tuple(targets), planner, position_weights,
            action_weights,
        )  # fmt: skip
        term = TerminationCondition(cancel, prm.time_budget_s, prm.max_states, prm.max_requests)
        return self.solve(problem, term, progress=progress, on_global_plan=on_global_plan)

    def solve(
        self,
        problem: PlanningProblem,
        term: TerminationCondition,
        *,
        progress: ProgressCallback | None = None,
        on_global_plan: Callable[[GlobalPlan], None] | None = None,
        memory: RuleMemory | None = None,
    ) -> LocalResult:
        """One iteration on a problem until it is solved or `term` says stop; `memory`: the
        previous iteration's `LocalResult.memory` in a learning run (None: a fresh run)."""
        t0 = time.perf_counter()
        prm = self.params
        standable = problem.planner.standable
        request = partial(self._request, problem, term, on_global_plan)
        start = self.initial_state(problem.start)
        try:
            first = request(problem.start_cell, 0, problem.start.yaw)
        except BodyBlockedError as exc:  # the body fits nowhere: a verdict, before any step
            if exc.verdict is None:
                raise
            return blocked_result(start, exc.verdict, time.perf_counter() - t0)
        walk = Walk(prm, self.spec, problem.goal, self.h_th, start, problem.start_cell, first)
        term.scale_budget(walk.plan_length_m(), prm.time_budget_ref_m)
        self.learning.begin(memory)
        stopped = impassable = None
        while not (stopped := term.check(walk.attempts, len(walk.states), walk.requests)):
            s = walk.states[-1]
            target, frame = walk.target(self._pose_over_ground)
            cand, acc, swing_path, moved, turned = self.propagate(s, target, frame, walk.acc)
            walk.attempts += 1
            verdict = self.check(cand, swing_path, previous=s)
            if verdict.valid:
                walk.accept(accepted(cand, verdict), acc)
                if progress is not None and len(walk.states) % 32 == 0:
                    progress(len(walk.states), walk.requests, walk.i)
                if walk.advance(moved, turned):
                    break
                continue
            if walk.absorb(verdict, standable):
                continue
            # The global path is invalid around g_i: learn, back up, request a new plan.
            answer = self.learning.invalidate(
                walk.failure(verdict), standable, problem.position_weights, problem.action_weights
            )
            walk.learned(answer)
            stopped = term.may_request(walk.requests) or answer.stop
            if stopped:
                impassable = answer.impassable if stopped is answer.stop else None
                break
            try:
                walk.follow(request(*walk.back_up(answer.backup)))
            except NoPathError as exc:
                why = f"no global path after learning around {walk.where()}: {exc}"
                stopped = Stop(StopReason.NO_GLOBAL_PATH, why)
                break
        return walk.result(stopped, impassable, time.perf_counter() - t0, self.learning.memory)

    def _request(
        self,
        problem: PlanningProblem,
        term: TerminationCondition,
        on_global_plan: Callable[[GlobalPlan], None] | None,
        cell,
        segment: int,
        yaw: float,
    ) -> GlobalPlan:
        """A global plan from `cell` (in waypoint segment `segment`, the body at `yaw`) through
        the problem's targets, on the weights learned so far."""
        prm = self.params
        planner = problem.planner
        plan = planner.plan(
            cell,
            problem.targets,
            first_segment=segment,
            start_heading=planner.heading_of(yaw),  # None for the position-only search
            action_weights=problem.action_weights,
            position_weights=problem.position_weights,
            max_expansions=prm.max_expansions,
            cancel=term.cancel,
            position_in_cost=not prm.paper_rules,
        )
        if on_global_plan is not None:
            on_global_plan(plan)
        return plan


__all__ = [
    "FollowedPath",
    "Invalidation",
    "LocalPlanner",
    "LocalPlannerParams",
    "LocalResult",
    "RobotState",
    "path_length",
    "validity_checker",
]


def validity_checker(robot, workspace, world, params: LocalPlannerParams) -> StateValidityChecker:
    """The validity checker a local planner with `params` uses on `world` (callers that build
    their own pass it to `LocalPlanner`)."""
    return StateValidityChecker(
        robot, workspace, world, margin=params.balance_margin,
        joint_step_max=params.joint_step_max, spacing=params.check_spacing,
        clearance=params.shank_clearance,
    )  # fmt: skip
