"""The local planner's data: its tuning, one 18-variable state, one learned invalidation and
what one iteration returns (plain frozen data, shared by the planner, the session and the
exports)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin

from .global_planner import GlobalPlan
from .reasons import Reason, StopReason

if TYPE_CHECKING:
    from .learning_rule import Impassable, RuleMemory


@dataclass(frozen=True)
class LocalPlannerParams:
    """Tuning of the local planner; lengths in metres, angles in radians."""

    step_max: float = 0.02
    """δ_p^max: the largest trunk translation between two states."""
    rot_max: float = math.radians(6.0)
    """δ_r^max: the largest trunk rotation between two states."""
    lookahead: int = 3
    """Global cells ahead used for the heading (0 = the paper's g_i alone)."""
    max_pitch: float = math.radians(25.0)
    """Trunk pitch and roll never exceed this, whatever the terrain."""
    terrain_window: float = 0.15
    """Half-length (m) of the ground window around each hip that sets the trunk's tilt."""
    gait: Literal["paper", "crawl"] = "paper"
    """The gait and the checks that go with it. "paper" (the default): the paper's gait, the
    leg with the largest accumulated hip displacement swings while the trunk moves on, each
    state checked on its own (support, IK, collisions, strict feet, self-collision) and the
    swing at `swing_samples` points. "crawl": a quasi-static crawl (`crawl`): body shifts
    move the centre of mass over the three feet that stay before a leg lifts, and
    `StateValidityChecker.check_crawl` adds balance, joint continuity, the motion between
    states and the whole swing sampled every `check_spacing`; converges on stairs10 for go1,
    go2 and a1 only (docs/robots.md, "Nine robots crawling stairs10"), at about 3x the states."""
    swing_trigger: float = 0.015
    """Accumulated hip displacement after which a leg is lifted (the gait rule)."""
    gait_tie: float = 0.03
    """(Crawl only.) Accumulated hip displacements (m) this close to the largest count as tied;
    a tie goes to the next leg in the crawl order (hind-left, fore-left, hind-right, fore-
    right)."""
    step_lead: float = 0.03
    """A new foothold lands this far ahead of the nominal one along the direction of travel."""
    swing_clearance: float = 0.04
    """Apex of a swing above the highest ground between lift-off and touch-down (m)."""
    swing_samples: int = 3
    """Points checked along each swing (IK and collisions), besides the apex the state shows;
    at 3 the first is past the straight lift over the old foothold (free: the foot stood
    there). The paper's gait only; the crawl samples every `check_spacing`."""
    balance_margin: float = 0.02
    """(Crawl only.) The centre of mass stays this far (m) inside the standing feet's polygon in
    every checked configuration; scaled down for small stances (`balance.stance_margin`)."""
    balance_slack: float = 0.005
    """(Crawl only.) A body shift aims this much (m) deeper than `balance_margin`, so that the
    swing that follows keeps the margin as its leg moves."""
    shift_advance: float = 1.0
    """(Crawl only.) The share of the step along the path (eqs. 3–5) a body-shift state keeps
    besides moving the centre of mass into the next support triangle. 1: the trunk moves on
    while it shifts (go1 on stairs10: 782 states, converged); 0: it shifts sideways only, at
    about three times the states (go1: ~2,600). Where a leg would run out of reach the
    stride rule (`stride_margin`) shortens the step instead (go2's hind knees)."""
    stride_margin: float = 0.03
    """(Crawl only.) The stride rule (`CrawlGait._within_stride`): the trunk steps on only as
    far as every standing foot, moved this much (m) farther behind along the step, stays
    within its leg's reach; else a half, a quarter or none of the step. 0: no rule."""
    min_stride: float = 0.0
    """(Crawl only.) A swing's foothold lands at least this share of the standing height ahead
    of where its foot stood, along the direction of travel (`CrawlGait._stride_lead`; 0: off).
    The foothold is placed under the hip of the swing state's trunk; HyQ's centre of mass lies
    3.9 cm ahead of its feet's middle, so each front swing first shifts the trunk 5-10 cm back
    over the hind feet, and a front foot placed under that hip landed where it stood: the
    robot walked in place (20,000 states at x = -1.0 m). Scaled with the leg, as a step is."""
    shank_clearance: float = 0.0
    """(Crawl only.) The legs' shapes other than the soles (shanks above the foot, thighs)
    keep this far (m) from the scene in every checked configuration: a calf a hair from a
    nosing touches it in physics at the first tracking error. 0: touching only is refused."""
    joint_step_max: float = 0.3
    """(Crawl only.) Largest change (rad) of a planted leg's joint between two checked
    configurations (states and the motion between them); a swing leg's between two swing
    samples."""
    check_spacing: float = 0.01
    """(Crawl only.) Largest move (m) of any robot point between two checked configurations: the
    motion between states and every swing (lift-off, travel, drop) are sampled this densely."""
    foothold_shifts: tuple[float, ...] = (0.0, -0.04, 0.04, -0.08)
    """Candidate shifts of a foothold along the heading, tried in order until one is flat."""
    edge_margin: float = 0.03
    """A foothold is flat when the surface ± this along the heading is level with it."""
    flat_tolerance: float = 0.01
    """Height difference that still counts as level."""
    repulsion_gain: float = 0.15
    """‖d‖ added per failed state, as a fraction of the voxel size."""
    backup: int = 1
    """j: how many more achieved global poses to back up after an invalidation."""
    max_backup: int = 4
    """j grows by one each time the same cell fails again in an iteration, up to this."""
    action_penalty: float = 2.0
    """Added (in voxel units) to an action weight on top of ‖d‖ per invalidation."""
    position_penalty: float = 1.0
    """Added (in voxel units) to a positional weight on top of ‖d‖ per invalidation."""
    spread_penalty: float = 1.0
    """Positional weight (voxel units) given to the cells whose envelope holds a contact
    point, falling linearly to a fifth of it at the envelope's edge."""
    goal_failures: int = 3
    """Invalidations at the goal cell after which the iteration stops: the goal pose itself
    fails (a box against the robot standing there), and no replan can move it."""
    max_attempts: int = 12
    """Failed states at one target after which it is declared invalid even if d stays put."""
    max_requests: int = 400
    """Global plan requests per iteration before the iteration stops as partial."""
    max_states: int = 20000
    """States per iteration before the iteration stops as partial."""
    max_expansions: int | None = 5_000_000
    """A* budget per request."""
    time_budget_s: float | None = None
    """Wall-clock guard of one iteration, an outer safety net only (None: off, the default,
    and so in tests, benchmarks and experiments). Iterations are bounded by work
    (`max_states`, `max_requests`), which gives the same result at any load; when the guard
    fires the result says so (`StopReason.TIME_BUDGET`) and depends on the load. The CLI's `plan`
    and `serve` set it (`gait_params`: `GUARD_S`, the crawl `CRAWL_TIME_BUDGET_S`)."""
    time_budget_ref_m: float | None = 10.0
    """`time_budget_s` is for a first global path up to this long; a longer one scales the
    budget in proportion (a 117 m walk across a 50 m building gets 234 s, not a room's 20 s).
    None: the plain budget whatever the length."""
    escalations: int | None = 3
    """Repeats of a failure at one passage that taught nothing new before it is declared
    impassable for this robot (`learning_rule`); each repeat first spreads the weights over the
    passage, blocks the failing heading band and backs up further. None: never escalate (the
    weights grow until `max_requests`)."""
    escalation_penalty: float = 20.0
    """Weight (voxel units, times the repeat count) an escalation puts on the passage's cells
    and on the failing band of moves into them."""
    heading_band_deg: float = 45.0
    """Moves within this angle of the failing move into the passage form the blocked band."""
    paper_rules: bool = False
    """Learn exactly as the paper says (positional weights in the heuristic, one weighted
    cell per failure, d stops at g_i's cell border, fixed j, the paper's eq. 6 gains: 5 mm
    per contact failure, 0.05·h_th down otherwise), for comparison."""

    def __post_init__(self) -> None:
        if self.gait not in GAITS:
            raise ValueError(f"gait must be one of {', '.join(GAITS)}, not {self.gait!r}")


GAITS = ("paper", "crawl")
"""The gaits `LocalPlannerParams.gait` may name."""

GUARD_S = 120.0
"""The wall-clock guard of one iteration where a front end picks the gait (`gait_params`):
far past what a work-bounded iteration takes, so that it fires only on a machine that is
stuck, and the result then says so."""

CRAWL_TIME_BUDGET_S = 300.0
"""The crawl's guard (`gait_params`): a stairs10 crawl iteration took 15–45 s on the loaded
2-core machine."""


def gait_params(gait: str) -> LocalPlannerParams:
    """The default tuning for `gait` ("paper" or "crawl"), as the CLI's `--gait` gives it: the
    library's, plus the wall-clock guard as an outer safety net."""
    if gait == "crawl":
        return LocalPlannerParams(gait="crawl", time_budget_s=CRAWL_TIME_BUDGET_S)
    return LocalPlannerParams(gait=gait, time_budget_s=GUARD_S)  # type: ignore[arg-type]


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
    """Foot positions (4, 3) in world metres; the swing foot at its apex."""
    on_surface: np.ndarray
    """(4,) bool: which feet stand on a surface."""
    swing: int
    """Index of the lifted leg, -1 when all four stand."""
    touchdown: np.ndarray | None = None
    """(3,) where the swing foot lands in the next state (None when no leg swings)."""
    touchdown_on: bool = False
    """Whether that touch-down point lies on a surface."""
    next_swing: int = -1
    """In a body-shift state (all four feet down): the leg the gait lifts next, whose
    support triangle the shift moves the centre of mass into; -1 otherwise."""
    landing: np.ndarray | None = None
    """(3,) in a swing state: the swing leg's joints at its touch-down, where the checked
    swing ended (the touch-down state takes them, on the same branch)."""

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
    reason: Reason
    """The failed rule: 'support', 'reach', 'knee', 'hip', 'collision', 'swing',
    'continuity', 'balance' or 'motion' (see `validity.Verdict`)."""
    spread: int = 0
    """Cells weighted around the contacts besides g_i."""
    links: tuple[str, ...] = ()
    """The robot links in contact (collision and swing failures)."""
    legs: tuple[int, ...] = ()
    """The legs that failed (IK, swing)."""


@dataclass(frozen=True)
class FollowedPath:
    """The global path the final local path followed, start to goal: the stretches of each
    global plan it walked, in order. A replan starts from a cell the robot backed up to, so
    the last plan alone (`LocalResult.global_plan`) covers only the way from there."""

    pieces: tuple[np.ndarray, ...]
    """(N_k, 3) int cells per piece; piece k+1 starts where the robot left piece k."""
    requests: tuple[int, ...]
    """The request (1 = the first plan) each piece came from."""

    @property
    def cells(self) -> np.ndarray:
        """All the pieces' cells as one (N, 3) path."""
        if not self.pieces:
            return np.zeros((0, 3), np.int64)
        return np.concatenate(self.pieces).astype(np.int64).reshape(-1, 3)

    @property
    def replans(self) -> np.ndarray:
        """(R, 3) the cells where a replanned piece begins."""
        firsts = [p[0] for p in self.pieces[1:] if len(p)]
        return np.asarray(firsts, np.int64).reshape(-1, 3)


def followed_path(
    reached: Sequence[tuple[int, int, int]], requests: Sequence[int], last, last_request: int
) -> FollowedPath:
    """The FollowedPath of the global cells reached before the last plan began (`reached[m]`
    while plan `requests[m]` was followed) and the last plan (request `last_request`)."""
    pieces: list[list] = []
    ids: list[int] = []
    for cell, req in zip(reached, requests, strict=True):
        if ids and ids[-1] == req:
            pieces[-1].append(cell)
        else:
            pieces.append([cell])
            ids.append(int(req))
    out = [np.asarray(p, np.int64).reshape(-1, 3) for p in pieces]
    out.append(np.asarray(last.cells, np.int64).reshape(-1, 3))
    ids.append(int(last_request))
    return FollowedPath(tuple(out), tuple(ids))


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
    """Why the iteration stopped short of the goal, for the operator ('' when it reached it)."""
    stop_reason: StopReason = StopReason.REACHED
    """Why the iteration ended, as a name to branch on (`partial_reason` is its sentence)."""
    time_s: float = 0.0
    followed: FollowedPath | None = None
    """The whole global path the local path followed, with its replanned pieces."""
    impassable: Impassable | None = None
    """The verdict when learning declared a passage impassable (`stop_reason` is IMPASSABLE)."""
    escalations: int = 0
    """Escalations of the learning rule in this iteration (repeats that taught nothing)."""
    memory: RuleMemory | None = None
    """What the learning rule hands the next iteration of the run (`learning_rule`)."""


def path_length(states: Sequence[RobotState]) -> float:
    """Trunk path length in metres (the paper counts states; this is the metric distance)."""
    if len(states) < 2:
        return 0.0
    p = np.array([s.position for s in states])
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
