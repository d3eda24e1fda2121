"""The global planner of the paper (IV.A): A* over standable trunk cells, through waypoints.

It snaps continuous poses to standable cells and chains A* segments through the operator's
waypoints (the paper's "feature points"), so the local planner can ask for a new plan from any
cell of the old one and still pass the waypoints it has not reached yet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidPoseError, NoPathError
from ..mapping.grid import GridSpec
from .components import unreachable_message, where
from .grid_astar import GridPath, grid_astar


@dataclass(frozen=True)
class GlobalPlan:
    """A chained global path with the waypoint segment each cell belongs to."""

    cells: np.ndarray
    """(N, 3) int cells from the first cell to the goal cell."""
    segment: np.ndarray
    """(N,) int: index of the next waypoint still ahead of each cell (len(waypoints) = goal)."""
    cost: float
    """Sum of the segments' A* costs (voxel units)."""
    expansions: int
    """A* expansions over all segments."""
    partial: bool = False
    """True when a search budget ran out and the last segment ends short of its target."""


def snap_to_standable(
    standable: np.ndarray, spec: GridSpec, position: np.ndarray, *, what: str, search: int = 3
) -> tuple[int, int, int]:
    """The standable cell for a trunk position: its own cell, else the nearest one in its column
    (then its neighbourhood) within `search` voxels; raises InvalidPoseError when there is none."""
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidPoseError(f"{what} position must be three finite numbers, got {position!r}")
    idx = spec.world_to_index(p)
    if not spec.contains(idx):
        lo, hi = spec.origin_array, spec.upper
        raise InvalidPoseError(
            f"{what} {tuple(np.round(p, 3).tolist())} is outside the map "
            f"(x {lo[0]:.2f}..{hi[0]:.2f}, y {lo[1]:.2f}..{hi[1]:.2f}, z {lo[2]:.2f}..{hi[2]:.2f})"
        )
    if standable[tuple(idx)]:
        return tuple(int(v) for v in idx)
    r = search
    lo = np.maximum(idx - r, 0)
    hi = np.minimum(idx + r + 1, standable.shape)
    block = standable[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
    cand = np.argwhere(block)
    if len(cand) == 0:
        raise InvalidPoseError(
            f"{what} {tuple(np.round(p, 3).tolist())} is not a place the robot can stand "
            "(inside an obstacle, too high or too low above the ground, or too close to a wall)"
        )
    cand = cand + lo
    # Prefer the same column (vertical offsets cost less than sideways ones).
    delta = (cand - idx) * np.array([2.0, 2.0, 1.0])
    best = cand[np.argmin(np.einsum("ij,ij->i", delta, delta))]
    return tuple(int(v) for v in best)


def snap_notice(spec: GridSpec, position, cell, what: str) -> str | None:
    """What the operator should hear when a pose was moved to a standable cell: None when
    `cell` is the position's own cell, else the distance moved and where to."""
    p = np.asarray(position, dtype=float)
    if tuple(int(v) for v in spec.world_to_index(p)) == tuple(int(v) for v in cell):
        return None
    dist = float(np.linalg.norm(spec.index_to_world(np.asarray(cell)) - p))
    return (
        f"{what} moved {dist:.2f} m to the nearest standable cell, at {where(spec, cell)} "
        f"(it was at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m)"
    )


class GlobalPlanner:
    """A* through an ordered list of waypoint cells on one standable array."""

    def __init__(self, standable: np.ndarray, spec: GridSpec, guide=None, explain=None) -> None:
        self.standable = standable
        self.spec = spec
        self.guide = guide
        """A `planning.guide.CoarseGuide` over `standable` (large grids), or None."""
        self.explain = explain
        """(start cell, goal cell) -> one clause saying what separates them, or None: added
        to the error when no path joins two waypoints (`PlanningWorld.separation_clause`)."""

    def plan(
        self,
        start: Sequence[int],
        targets: Sequence[Sequence[int]],
        *,
        first_segment: int = 0,
        action_weights=None,
        position_weights=None,
        max_expansions: int | None = None,
        cancel: np.ndarray | None = None,
        position_in_cost: bool = False,
    ) -> GlobalPlan:
        """Plan from `start` through `targets[first_segment:]` (the last target is the goal)."""
        cells = [np.asarray([start], dtype=np.int64)]
        segs = [np.asarray([first_segment], dtype=np.int64)]
        cost, expansions, partial = 0.0, 0, False
        here = tuple(int(v) for v in start)
        for s in range(first_segment, len(targets)):
            target = tuple(int(v) for v in targets[s])
            try:
                path: GridPath = grid_astar(
                    self.standable,
                    here,
                    target,
                    action_weights=action_weights,
                    position_weights=position_weights,
                    max_expansions=max_expansions,
                    cancel=cancel,
                    position_in_cost=position_in_cost,
                    guide=None if self.guide is None else self.guide.for_goal(target),
                )
            except NoPathError as exc:
                last = len(targets) - 1
                names = ("start" if s == first_segment else f"waypoint {s}", "goal")
                if s < last:
                    names = (names[0], f"waypoint {s + 1}")
                message = unreachable_message(
                    self.standable, self.spec, here, target,
                    start_name=names[0], goal_name=names[1],
                )  # fmt: skip
                if self.explain is not None:
                    message += f"; what separates them: {self.explain(here, target)}"
                raise NoPathError(message) from exc
            cells.append(path.cells[1:])
            # A cell reached on segment s has waypoint s behind it once it is the target itself.
            seg = np.full(len(path.cells) - 1, s, dtype=np.int64)
            if len(seg):
                seg[-1] = s + 1
            segs.append(seg)
            cost += path.cost
            expansions += path.expansions
            here = tuple(int(v) for v in path.cells[-1])
            if path.partial:
                partial = True
                break
        return GlobalPlan(np.concatenate(cells), np.concatenate(segs), cost, expansions, partial)
