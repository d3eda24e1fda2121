"""The state of one local-planning iteration's walk along the global path (paper IV.B): the
accepted states, the global poses g_i reached so far, the global plan followed now with its
cell centres (and body headings on a heading-aware plan), the index i of the target g_i, the
repulsive vector d (eq. 6), the gait's accumulators and the counters. `LocalPlanner.solve`
owns one per iteration and reads as the paper's loop because each step of it is one method
here: aim at the next target, accept a valid state, absorb a failure into d or give it up to
the learning rule, back up and follow the next plan, and say what the iteration produced."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..mapping.grid import GridSpec
from ..pose import Pose
from .global_planner import GlobalPlan
from .learning_rule import Failure, Response, RuleMemory
from .local_types import Invalidation, LocalPlannerParams, LocalResult, RobotState, followed_path
from .reasons import Reason, Stop, StopReason
from .terrain import yaw_of
from .validity import Verdict

Cell = tuple[int, int, int]
PoseOverGround = Callable[[np.ndarray, float, float], tuple[np.ndarray, np.ndarray]]
"""(x-y, height hint, yaw) -> the trunk's (position, rotation) over the ground there."""


def repulsion(
    verdict: Verdict, params: LocalPlannerParams, voxel: float, h_th: float
) -> np.ndarray:
    """One failed state's contribution to d (eq. 6): along the failed rule's push, scaled by
    the voxel size (the paper's rules: 5 mm per unit push on a contact, else −0.05 h_th in z)."""
    if params.paper_rules:
        hits = (Reason.COLLISION, Reason.FOOT, Reason.SWING, Reason.MOTION)
        if verdict.reason in hits and verdict.contacts:
            return 0.005 * verdict.push
        return np.array([0.0, 0.0, -0.05 * h_th])
    return params.repulsion_gain * voxel * verdict.push


class Walk:
    """One iteration's walk: what the loop of `LocalPlanner.solve` changes, and nothing else."""

    def __init__(
        self,
        params: LocalPlannerParams,
        spec: GridSpec,
        goal: Pose,
        h_th: float,
        start: RobotState,
        start_cell: Cell,
        plan: GlobalPlan,
    ) -> None:
        """Standing at `start` in `start_cell`, about to follow `plan` (the first request)."""
        self.params = params
        self.spec = spec
        self.goal = goal
        self.h_th = h_th
        self.states: list[RobotState] = [start]
        self.achieved: list[tuple[Cell, int, int]] = [(_cell(start_cell), 0, 0)]
        """achieved[m] = (cell, waypoint segment, index into states) of the m-th reached g_i."""
        self.achieved_by = [1]
        """The request whose plan each achieved cell was reached on."""
        self.plan_base = 0
        """achieved[plan_base] is where the plan followed now begins."""
        self.requests = 1
        self.attempts = 0
        self.invalidations: list[Invalidation] = []
        self.escalations = 0
        self.last_reason = ""
        self.arrived = False
        """The last target was reached (the goal, or the end of a partial plan)."""
        self._back = 0
        self._load(plan)

    def _load(self, plan: GlobalPlan) -> None:
        self.plan = plan
        self.centres = self.spec.index_to_world(plan.cells)
        self.yaws = plan.yaws()  # the body's heading along a heading-aware plan, else None
        self.n_cells = len(plan.cells)
        self.i = 1 if self.n_cells > 1 else 0
        self.d = np.zeros(3)
        self.acc = np.zeros(4)
        self.fails = 0

    @property
    def last(self) -> bool:
        """g_i is the plan's last cell."""
        return self.i >= self.n_cells - 1

    @property
    def at_goal(self) -> bool:
        """g_i is the goal of a complete plan."""
        return self.last and not self.plan.partial

    def plan_length_m(self) -> float:
        """Length of the plan followed now (m)."""
        steps = np.diff(np.asarray(self.plan.cells, dtype=float).reshape(-1, 3), axis=0)
        return float(np.linalg.norm(steps, axis=1).sum()) * self.spec.voxel_size

    # ----------------------------------------------------------------- one step
    def target(self, over_ground: PoseOverGround) -> tuple[np.ndarray, np.ndarray]:
        """The next target pose: g_i + d over the ground (the goal's x-y at a complete plan's
        end), its yaw toward the path `lookahead` cells ahead (the plan's heading on a
        heading-aware plan; the goal's yaw once near it)."""
        prm = self.params
        g = self.centres[self.i].copy()
        if self.at_goal:
            g[:2] = self.goal.xyz[:2]
        target_xy = g[:2] + self.d[:2]
        s = self.states[-1]
        near_goal = self.last and np.linalg.norm(target_xy - s.position[:2]) < 2 * prm.step_max
        if near_goal:
            yaw = self.goal.yaw if not self.plan.partial else yaw_of(s.rotation)
        else:
            # The crawl may aim farther, so that its body shifts do not yaw it (aim_factor).
            far = prm.lookahead * (prm.aim_factor if prm.gait == "crawl" else 1)
            ahead = self.centres[min(self.i + far, self.n_cells - 1)][:2]
            if self.at_goal:
                ahead = self.goal.xyz[:2]
            heading = ahead + self.d[:2] - s.position[:2]
            yaw = (
                math.atan2(heading[1], heading[0])
                if np.hypot(*heading) > 1e-6
                else yaw_of(s.rotation)
            )
            # The heading the global search found the body fits at. Not for the crawl: held at
            # one steady yaw its touch-downs land where the feet stood and it walks in place
            # (stairs10: 20,000 states, go1, go2 and a1 alike; docs/robots.md), so it keeps
            # aiming at the path ahead, as it did before the heading-aware search.
            if self.yaws is not None and prm.gait != "crawl":
                yaw = float(self.yaws[self.i])
        target, frame = over_ground(target_xy, g[2], yaw)
        target[2] += self.d[2]
        return target, frame

    def accept(self, state: RobotState, acc: np.ndarray) -> None:
        """A valid state joins the path; the gait's accumulators go on from it."""
        self.states.append(state)
        self.acc = acc
        self.fails = 0

    def advance(self, moved: float, turned: float) -> bool:
        """After an accepted state that moved `moved` and turned `turned` (‖δp‖, ‖δr‖
        unclamped): g_i is reached when the step was short; then the walk aims at g_{i+1},
        or, at the last cell, ends once the turn is done too and no leg swings (True)."""
        prm = self.params
        reached = moved < prm.step_max
        if self.last:
            if reached and turned < prm.rot_max and self.states[-1].swing < 0:
                self.arrived = True
            return self.arrived
        if reached:
            gi = _cell(self.plan.cells[self.i])
            self.achieved.append((gi, int(self.plan.segment[self.i]), len(self.states) - 1))
            self.achieved_by.append(self.requests)
            self.i += 1
            self.d = np.zeros(3)
        return False

    # ----------------------------------------------------------------- failures
    def absorb(self, verdict: Verdict, standable: np.ndarray) -> bool:
        """Add an invalid state's repulsion to d (eq. 6); True while g_i + d still lies where
        g_i may be taken (g_i's cell; past the paper, a standable cell within two voxels) and
        the tries at g_i are not used up, False when the global path is invalid around g_i."""
        prm = self.params
        spec = self.spec
        self.fails += 1
        self.last_reason = verdict.reason
        self.d = self.d + repulsion(verdict, prm, spec.voxel_size, self.h_th)
        gi = _cell(self.plan.cells[self.i])
        there = spec.world_to_index(self.centres[self.i] + self.d)
        if prm.paper_rules:
            absorbed = _cell(there) == gi
        else:
            # d may carry the trunk into a neighbouring cell as long as that is standable.
            inside = bool(np.all(there >= 0) and np.all(there < standable.shape))
            absorbed = (
                inside
                and (_cell(there) == gi or bool(standable[tuple(there)]))
                and float(np.linalg.norm(self.d)) <= 2.0 * spec.voxel_size
            )
        return absorbed and self.fails < prm.max_attempts

    def failure(self, verdict: Verdict) -> Failure:
        """The failure around g_i, as the learning rule takes it."""
        plan, i = self.plan, self.i
        gi = _cell(plan.cells[i])
        prev = _cell(plan.cells[i - 1]) if i > 0 else gi
        return Failure(gi, prev, self.d.copy(), verdict, self.at_goal, plan.cells, i, self.goal.xyz)

    def learned(self, answer: Response) -> None:
        """Record what the learning rule answered."""
        self.invalidations.append(answer.invalidation)
        self.escalations += answer.escalation > 0

    def back_up(self, j: int) -> tuple[Cell, int, float]:
        """Back up j achieved global poses (to g_{i-1-j}): drop the states walked since; the
        (cell, waypoint segment, yaw) the next global plan starts from."""
        back = self._back = max(0, len(self.achieved) - 1 - j)
        from_cell, segment, state_index = self.achieved[back]
        del self.achieved[back + 1 :]
        del self.achieved_by[back + 1 :]
        del self.states[state_index + 1 :]
        return from_cell, segment, yaw_of(self.states[state_index].rotation)

    def follow(self, plan: GlobalPlan) -> None:
        """Follow the plan requested after the last back-up from where it backed up to."""
        self.requests += 1
        self.plan_base = self._back
        self._load(plan)

    def where(self) -> tuple[float, ...]:
        """g_i's world position (m, rounded to cm), for messages."""
        gi = np.array(_cell(self.plan.cells[self.i]))
        return tuple(np.round(self.spec.index_to_world(gi), 2).tolist())

    # ----------------------------------------------------------------- the result
    def result(
        self, stopped: Stop | None, impassable, time_s: float, memory: Callable[[bool], RuleMemory]
    ) -> LocalResult:
        """What the iteration produced, stopped by `stopped` (None: it arrived, or it stopped
        on its own); `memory(reached)`: what the learning rule carries to the next one."""
        reached = self.arrived and not self.plan.partial
        if self.arrived and self.plan.partial:
            stopped = Stop(
                StopReason.SEARCH_BUDGET, "the global search budget ran out before the goal"
            )
        if reached:
            stopped = Stop(StopReason.REACHED, "")
        elif stopped is None:
            stopped = Stop(StopReason.STUCK, f"stopped ({self.last_reason or 'unknown'})")
        base = min(self.plan_base, len(self.achieved))
        followed = followed_path(
            [a[0] for a in self.achieved[:base]], self.achieved_by[:base], self.plan, self.requests
        )
        return LocalResult(
            states=self.states,
            requests=self.requests,
            reached_goal=reached,
            global_plan=self.plan,
            invalidations=self.invalidations,
            attempts=self.attempts,
            partial_reason=stopped.detail,
            stop_reason=stopped.reason,
            time_s=time_s,
            followed=followed,
            impassable=impassable,
            escalations=self.escalations,
            memory=memory(reached),
        )


def _cell(v) -> Cell:
    return (int(v[0]), int(v[1]), int(v[2]))


__all__ = ["Walk", "repulsion"]


def accepted(cand: RobotState, verdict: Verdict) -> RobotState:
    """The candidate with the joints (and a swing's landing joints) its check found."""
    return replace(cand, joints=np.asarray(verdict.joints).reshape(4, 3), landing=verdict.landing)
