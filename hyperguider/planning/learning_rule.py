"""The local planner's learning rule (paper IV.B) as its own component: what happens when the
global path is declared invalid around g_i. The action weight of (g_{i-1} → g_i) and the
positional weight of g_i are raised, contacts weight the cells around them, and the rule says
how far the walk backs up (j) before the next global plan is requested.

Past the paper, the rule cannot stall. A failure where the previous one failed (within the
body's width), whose plain learning taught nothing new (no weight the maps did not hold),
escalates: the weights are spread over the failing passage, the band of headings that failed
there is blocked, and the walk backs up further. After `LocalPlannerParams.escalations` such
repeats the passage is declared impassable for this robot, with one line that names the
place, the cause and what was measured there (`Impassable`) — but only where the map confirms
it (narrower than the robot needs to pass or to turn, or too low) and in a run where no
iteration reached the goal; elsewhere the rule keeps escalating and work bounds end the
iteration.

Failures that alternate between two places cannot dodge this: the rule keeps a repeat count
for each of the last `RECENT_PLACES` places, so A, B, A, B escalates both; and an iteration
whose failures alternate between them without teaching anything new stops after
`max_alternations` such failures (`StopReason.STUCK`, a line naming both places), where the
map leaves room and no verdict comes.

The planner holds one rule and calls `begin` at the start of each iteration (with the
previous iteration's `RuleMemory`, so that a passage that stalls iteration after iteration
escalates too), `invalidate` at each failure and `memory` at the end: that is the whole
interface."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..mapping.actions import action_index
from ..mapping.grid import GridSpec
from .local_types import Invalidation, LocalPlannerParams
from .passability import BodyNeeds
from .reasons import Stop, StopReason
from .validity import Verdict

Cell = tuple[int, int, int]

MAX_SPREAD = 200
"""At most this many cells are weighted around the contacts of one failure."""

GEOMETRIC = ("width", "turn", "headroom")
"""Causes the map measures: only these end learning with a verdict (a passage the map leaves
room in, where the body still fails, is not called impassable: the plan is pushed away)."""

_OFFSETS = np.array(
    [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
     if (dx, dy, dz) != (0, 0, 0)]
)  # fmt: skip
"""The 26 neighbour moves, as `mapping.actions` indexes them by their difference."""

RECENT_PLACES = 2
"""Places whose repeat counts the rule keeps (the last failure's and the one before it)."""


def max_alternations(escalations: int) -> int:
    """Fruitless failures alternating between recent places that end an iteration: enough for
    both places to pass their `escalations` (and get their verdict, if the map confirms one)."""
    return RECENT_PLACES * (escalations + 1) + 1


@dataclass(frozen=True)
class Measured:
    """What the map says about one place of a path (m), against what the robot needs there."""

    width: float
    """Free width across the path at the trunk band (inf: open)."""
    headroom: float
    step: float
    needs: BodyNeeds


Probe = Callable[[np.ndarray, int], Measured | None]
"""(a global plan's cells, index of the failing cell) -> the measurement there, or None."""


@dataclass(frozen=True)
class Failure:
    """One declared-invalid stretch of global path, as the planner hands it to the rule."""

    cell: Cell
    """g_i."""
    previous: Cell
    """g_{i-1} (g_i itself on a plan's first cell)."""
    d: np.ndarray
    """The accumulated repulsive vector (eq. 6)."""
    verdict: Verdict
    """The last failed state's verdict."""
    at_goal: bool
    """g_i is the goal of a complete plan."""
    path: np.ndarray
    """(N, 3) cells of the global plan that failed."""
    index: int
    """i: g_i's index in `path`."""
    goal: np.ndarray
    """(3,) the goal position (m), for the message when the robot cannot stand there."""


@dataclass(frozen=True)
class Impassable:
    """The verdict that ends learning at one passage: this robot does not get through."""

    position: np.ndarray
    """(3,) world position of the failing cell (m)."""
    cause: str
    """'width', 'turn', 'headroom' or the failed rule (e.g. 'collision') when the map leaves
    room and the body still fails there."""
    measured: float
    """The measured free width there (m; inf: open)."""
    needed: float
    """What the robot needs for `cause` (m; nan when the cause is a rule, not a size)."""
    text: str
    """One line: place, cause, measurement."""


@dataclass(frozen=True)
class RuleMemory:
    """What the rule carries from one iteration of a learning run to the next (on the
    iteration's `LocalResult`, so that it is a function of the run, never of which thread
    computed what): the place of the last failure, how many fruitless repeats it has had, and
    whether an iteration of the run got through to the goal (then the rule keeps escalating,
    to make the first plan avoid the place, but calls nothing impassable in this run)."""

    place: Cell | None = None
    repeats: int = 0
    got_through: bool = False


@dataclass(frozen=True)
class Response:
    """What the planner does after a failure."""

    invalidation: Invalidation
    backup: int
    """j: achieved global poses to back up before the next request."""
    escalation: int = 0
    """How many times in a row this passage failed and taught nothing new (0: plain rule)."""
    stop: Stop | None = None
    """Set when the iteration must stop (goal blocked, passage impassable)."""
    impassable: Impassable | None = None


class LearningRule:
    """The learning rule of one local planner (one planning thread)."""

    def __init__(
        self,
        params: LocalPlannerParams,
        spec: GridSpec,
        envelope: tuple[float, float, float],
        probe: Probe | None = None,
    ) -> None:
        self.params = params
        self.spec = spec
        self.envelope = envelope
        """(radius, depth below the trunk, height above it) of the body envelope (m)."""
        self.probe = probe
        self.begin()

    def begin(self, memory: RuleMemory | None = None) -> None:
        """Start an iteration: the back-up counts start afresh; the escalation goes on from
        `memory` (the previous iteration's `LocalResult.memory`; None: a fresh run)."""
        memory = memory or RuleMemory()
        self._failures_at: dict[Cell, int] = {}
        self._place = memory.place
        self._repeats = memory.repeats
        self._got_through = memory.got_through
        self._others: list[tuple[Cell, int]] = []
        """The other recent places (most recent first) and their repeat counts."""
        self._alternations = 0
        """Fruitless failures in a row that moved between recent places (this iteration)."""

    def memory(self, reached_goal: bool) -> RuleMemory:
        """What the next iteration starts from, after one that did (or did not) reach the
        goal."""
        return RuleMemory(self._place, self._repeats, self._got_through or reached_goal)

    # ----------------------------------------------------------------- the rule
    def invalidate(self, f: Failure, standable: np.ndarray, pos_w, act_w) -> Response:
        """Learn from `f` into the weight maps and say how to go on."""
        prm = self.params
        vox = self.spec.voxel_size
        gi, prev, verdict = f.cell, f.previous, f.verdict
        known = len(pos_w) + len(act_w)
        dn = float(np.linalg.norm(f.d)) / vox
        if prev != gi:
            act_w.add((prev, action_index(np.subtract(gi, prev))), prm.action_penalty + dn)
        pos_w.add(gi, prm.position_penalty + dn)
        spread = 0
        if not prm.paper_rules and verdict.contacts:
            spread = self._spread(verdict.contacts, standable, pos_w)
        links = tuple(sorted({c.link for c in verdict.contacts}))
        inv = Invalidation(gi, prev, f.d.copy(), verdict.reason, spread, links, verdict.legs)
        learned = len(pos_w) + len(act_w) > known

        n = self._failures_at[gi] = self._failures_at.get(gi, 0) + 1
        if f.at_goal and n >= prm.goal_failures:
            what = ", ".join(links) if links else verdict.reason
            where = _xyz(f.goal)
            text = (
                f"the robot cannot stand at the goal {where} ({what}); move the goal or the "
                "obstacles near it"
            )
            return Response(inv, 0, stop=Stop(StopReason.GOAL_BLOCKED, text))
        j = prm.backup
        if not prm.paper_rules:
            j = min(prm.backup + n - 1, prm.max_backup)
        if prm.paper_rules or prm.escalations is None:
            return Response(inv, j)

        before = self._place
        k = self._escalation(gi, learned)
        moved = before is not None and self._place is not None and before != self._place
        alternated = moved and not learned and k > 0
        if alternated:
            self._alternations += 1
        elif learned:
            self._alternations = 0
        if self._alternations >= max_alternations(prm.escalations):
            a, b = (self.spec.index_to_world(np.asarray(c)) for c in (before, self._place))
            text = (
                f"learning stalled: {self._alternations} failures in a row alternated between "
                f"({a[0]:.2f}, {a[1]:.2f}) m and ({b[0]:.2f}, {b[1]:.2f}) m and taught nothing "
                "new"
            )
            return Response(inv, j, k, stop=Stop(StopReason.STUCK, text))
        if k == 0:
            return Response(inv, j)
        if k > prm.escalations:
            # A verdict only where the map confirms it (too narrow to pass or to turn, too
            # low), and never in a run that reached the goal: else keep pushing the plan away.
            verdict_ = None if self._got_through else self._impassable(f, links)
            if verdict_ is not None and verdict_.cause in GEOMETRIC:
                return Response(
                    inv, j, k, stop=Stop(StopReason.IMPASSABLE, verdict_.text), impassable=verdict_
                )
            k = prm.escalations
        self._escalate(f, k, standable, pos_w, act_w)
        return Response(inv, prm.max_backup + k, k)

    def _escalation(self, gi: Cell, learned: bool) -> int:
        """How many failures at this place taught nothing new (0: not a repeat). A place is
        one of the last `RECENT_PLACES` failures' places within the body's width of g_i."""
        place = self._place
        if place is None or not self._near(place, gi):
            recent = [(p, r) for p, r in self._others if self._near(p, gi)]
            if place is not None:
                self._others.insert(0, (place, self._repeats))
            if recent:  # back at a recent place: its count goes on
                self._others.remove(recent[0])
                self._place, self._repeats = recent[0]
            else:
                self._place, self._repeats = gi, 0
            del self._others[RECENT_PLACES - 1 :]
            if not recent:
                return 0
        if not learned:
            self._repeats += 1
        return self._repeats

    def _near(self, a: Cell, b: Cell) -> bool:
        """Within the body's width of each other, and at most two layers apart."""
        r = 2.0 * self.envelope[0] / self.spec.voxel_size
        return math.hypot(a[0] - b[0], a[1] - b[1]) <= max(r, 1.5) and abs(a[2] - b[2]) <= 2

    # ----------------------------------------------------------------- escalation
    def _escalate(self, f: Failure, k: int, standable: np.ndarray, pos_w, act_w) -> None:
        """Spread the weights over the passage around g_i (wider each time) and block the band
        of headings the failing move took into it."""
        prm = self.params
        vox = self.spec.voxel_size
        cells = self._passage(f.cell, k, standable)
        gi = np.asarray(f.cell)
        dist = np.hypot(*(cells[:, :2] - gi[:2]).T) * vox
        radius = max(float(dist.max(initial=0.0)), vox)
        w = prm.escalation_penalty * k * (1.0 - 0.5 * dist / radius)
        for c, wc in zip(cells, w, strict=True):
            pos_w.add(_cell(c), float(wc))
        heading = np.subtract(f.cell, f.previous)[:2].astype(float)
        if not np.any(heading) and len(f.path) > f.index + 1:
            heading = np.subtract(f.path[f.index + 1], f.cell)[:2].astype(float)
        if not np.any(heading):
            return
        heading /= np.linalg.norm(heading)
        moves = _OFFSETS[:, :2].astype(float)
        norm = np.linalg.norm(moves, axis=1)
        ok = norm > 0
        cos = np.full(len(moves), -1.0)
        cos[ok] = moves[ok] @ heading / norm[ok]
        band = _OFFSETS[cos >= math.cos(math.radians(prm.heading_band_deg)) - 1e-9]
        for c in cells:
            for a in band:
                act_w.add((_cell(c - a), action_index(a)), prm.escalation_penalty * k)

    def _passage(self, gi: Cell, k: int, standable: np.ndarray) -> np.ndarray:
        """(M, 3) standable cells within k body widths of g_i, a layer above and below."""
        spec = self.spec
        r = int(math.ceil(k * 2.0 * self.envelope[0] / spec.voxel_size))
        lo = np.maximum(np.subtract(gi, (r, r, 1)), 0)
        hi = np.minimum(np.add(gi, (r + 1, r + 1, 2)), standable.shape)
        idx = np.argwhere(standable[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]) + lo
        keep = np.hypot(idx[:, 0] - gi[0], idx[:, 1] - gi[1]) <= r
        return np.vstack([idx[keep], np.asarray([gi])]).astype(np.int64)

    def _impassable(self, f: Failure, links: tuple[str, ...]) -> Impassable:
        """The verdict's line, from what the map measures at g_i."""
        p = self.spec.index_to_world(np.asarray(f.cell))
        where = f"no way through at ({p[0]:.2f}, {p[1]:.2f}) m"
        rule = str(f.verdict.reason) + (f": {', '.join(links)}" if links else "")
        m = self.probe(np.asarray(f.path), f.index) if self.probe is not None else None
        if m is None:
            text = f"{where}: every try fails there ({rule})"
            return Impassable(p, str(f.verdict.reason), math.inf, math.nan, text)
        needs = m.needs
        width = "open" if not math.isfinite(m.width) else f"{m.width:.2f} m"
        if m.width < needs.width:
            cause, need, what = "width", needs.width, "to pass"
        elif m.width < needs.turn:
            cause, need, what = "turn", needs.turn, "to turn"
        elif m.headroom < needs.headroom:
            text = (
                f"{where}: headroom {m.headroom:.2f} m where {needs.name} needs "
                f"{needs.headroom:.2f} m ({rule})"
            )
            return Impassable(p, "headroom", m.width, needs.headroom, text)
        else:
            text = (
                f"{where}: free width {width} ({needs.name} needs {needs.width:.2f} m to pass, "
                f"{needs.turn:.2f} m to turn), yet every try fails there ({rule})"
            )
            return Impassable(p, str(f.verdict.reason), m.width, math.nan, text)
        text = f"{where}: free width {width} where {needs.name} needs {need:.2f} m {what} ({rule})"
        return Impassable(p, cause, m.width, need, text)

    # ----------------------------------------------------------------- contacts
    def _spread(self, contacts, standable: np.ndarray, position_weights) -> int:
        """Weight every standable cell whose body envelope holds a contact point."""
        prm = self.params
        spec = self.spec
        radius, depth, height = self.envelope
        seen: dict[Cell, float] = {}
        for c in contacts:
            p = np.asarray(c.point, dtype=float)
            lo = spec.world_to_index(p - [radius, radius, height])
            hi = spec.world_to_index(p + [radius, radius, depth]) + 1
            lo = np.maximum(lo, 0)
            hi = np.minimum(hi, standable.shape)
            if np.any(hi <= lo):
                continue
            block = standable[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
            idx = np.argwhere(block) + lo
            if not len(idx):
                continue
            centres = spec.index_to_world(idx)
            dist = np.hypot(centres[:, 0] - p[0], centres[:, 1] - p[1])
            keep = dist <= radius
            w = prm.spread_penalty * (1.0 - 0.8 * dist[keep] / radius)
            for cell, wi in zip(map(_cell, idx[keep]), w, strict=True):
                if wi > seen.get(cell, 0.0):
                    seen[cell] = float(wi)
        # The heaviest first, at most MAX_SPREAD cells per failure.
        best = sorted(seen.items(), key=lambda kv: -kv[1])[:MAX_SPREAD]
        for cell, wi in best:
            position_weights.add(cell, wi)
        return len(best)


def passage_probe(
    occupied: Callable[[], np.ndarray], spec: GridSpec, standability, needs: BodyNeeds
) -> Probe:
    """A `Probe` on a world's live occupancy, `occupied()` (called on the thread that owns
    the world, when a verdict is due)."""
    from .passability import profile

    def probe(cells: np.ndarray, index: int) -> Measured | None:
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        if not len(cells):
            return None
        lo, hi = max(0, index - 3), min(len(cells), index + 4)
        prof = profile(occupied(), spec, standability, cells[lo:hi])
        i = index - lo
        return Measured(float(prof.width[i]), float(prof.headroom[i]), float(prof.step[i]), needs)

    return probe


def _cell(v) -> Cell:
    return (int(v[0]), int(v[1]), int(v[2]))


def _xyz(p) -> tuple[float, ...]:
    return tuple(np.round(np.asarray(p, dtype=float), 2).tolist())


__all__ = [
    "MAX_SPREAD",
    "RECENT_PLACES",
    "Failure",
    "Impassable",
    "LearningRule",
    "Measured",
    "Probe",
    "Response",
    "RuleMemory",
    "max_alternations",
    "passage_probe",
]
