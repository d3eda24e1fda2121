"""The global planner of the paper (IV.A): A* over standable trunk cells, through waypoints.

It snaps continuous poses to standable cells and chains A* segments through the operator's
waypoints (the paper's "feature points"), so the local planner can ask for a new plan from any
cell of the old one and still pass the waypoints it has not reached yet.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidPoseError, NoPathError
from ..mapping.grid import GridSpec
from ._astar_kernel import GUIDE_WEIGHT
from .components import unreachable_message, where
from .grid_astar import GridPath, grid_astar
from .heading_astar import BodyBlockedError, heading_astar, heading_of_yaw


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
    headings: np.ndarray | None = None
    """(N,) int heading bin of the body at each cell (yaw = 2π h / heading_bins), or None
    from the position-only search: the heading it leaves the cell with (and arrives at the
    next one with). Where it differs from the previous cell's, the body turns on the spot in
    this cell before it moves on; the last cell's is the heading it arrives with."""
    heading_bins: int = 0
    """Number of heading bins (`mapping.footprint.HEADINGS`), 0 without headings."""
    heuristic_expansions: int = 0
    """Cells the heading-aware search's backward heuristic searches expanded (not included
    in `expansions`, which counts (cell, heading) nodes)."""

    def yaws(self) -> np.ndarray | None:
        """(N,) body yaw (rad, in (-π, π]) at each cell, or None without headings."""
        if self.headings is None:
            return None
        a = self.headings * (2 * np.pi / self.heading_bins)
        return np.arctan2(np.sin(a), np.cos(a))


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


def _merge_turns(path):
    """The path with each turn on the spot folded into its cell: one entry per cell, holding
    the heading the body leaves it with (consumers keep consecutive cells distinct)."""
    cells = path.cells
    keep = np.ones(len(cells), dtype=bool)
    keep[:-1] = np.any(cells[1:] != cells[:-1], axis=1)
    return replace(path, cells=cells[keep], headings=path.headings[keep])


class GlobalPlanner:
    """A* through an ordered list of waypoint cells on one standable array; with `footprints`
    and `occupied`, the heading-aware search of `planning.heading_astar` instead."""

    def __init__(
        self, standable: np.ndarray, spec: GridSpec, guide=None, explain=None, *,
        footprints=None, occupied: np.ndarray | None = None, narrowest=None,
    ) -> None:  # fmt: skip
        self.standable = standable
        self.spec = spec
        self.guide = guide
        """A `planning.guide.CoarseGuide` over `standable` (large grids), or None."""
        self.footprints = footprints if occupied is not None else None
        """`mapping.footprint.HeadingFootprints` of the robot: plan over (cell, heading)."""
        self.occupied = occupied
        self.explain = explain
        """(start cell, goal cell) -> one clause saying what separates them, or None: added
        to the error when no path joins two waypoints (`PlanningWorld.separation_clause`)."""
        self.narrowest = narrowest
        """(N, 3) cells of the disk's way -> one clause naming its narrowest place, or None:
        added to the error when the cells join two waypoints but the body fits along no way
        (`PlanningWorld.narrowest_clause`), so the answer says where."""

    def heading_of(self, yaw: float) -> int | None:
        """The heading bin of a yaw (rad) for a heading-aware planner, else None."""
        if self.footprints is None:
            return None
        return heading_of_yaw(yaw, self.footprints.headings)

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
        start_heading: int | None = None,
    ) -> GlobalPlan:
        """Plan from `start` through `targets[first_segment:]` (the last target is the goal).
        `start_heading`: the body's heading bin at `start` for a heading-aware plan (None: any
        heading that fits there)."""
        cells = [np.asarray([start], dtype=np.int64)]
        segs = [np.asarray([first_segment], dtype=np.int64)]
        heads = [np.asarray([-1], dtype=np.int64)]
        cost, expansions, partial, back = 0.0, 0, False, 0
        here = tuple(int(v) for v in start)
        heading = start_heading
        for s in range(first_segment, len(targets)):
            target = tuple(int(v) for v in targets[s])
            search = dict(
                action_weights=action_weights,
                position_weights=position_weights,
                max_expansions=max_expansions,
                cancel=cancel,
                position_in_cost=position_in_cost,
            )
            try:
                if self.footprints is None:
                    path: GridPath = grid_astar(
                        self.standable, here, target, **search,
                        guide=None if self.guide is None else self.guide.for_goal(target),
                    )  # fmt: skip
                else:
                    # The backward heuristic search runs from the target to `here`: its
                    # guide is the field towards `here`. Where the position-only search is
                    # guided (weighted A*), so is this one, by the same factor.
                    guided = self.guide is not None
                    path = heading_astar(
                        self.standable, self.occupied, self.footprints, here, target, **search,
                        start_heading=heading,
                        guide=self.guide.for_goal(here) if guided else None,
                        weight=GUIDE_WEIGHT if guided else 1.0,
                    )  # fmt: skip
                    path = _merge_turns(path)
                    heads[0][0] = path.headings[0] if s == first_segment else heads[0][0]
                    heads.append(path.headings[1:])
                    heading = int(path.headings[-1])
                    back += path.heuristic_expansions
            except BodyBlockedError as exc:
                half = self.footprints.shape.half_length
                message = (
                    f"no way from {where(self.spec, here)} to {where(self.spec, target)} for "
                    f"the body ({2 * half:.2f} m long) at any of {self.footprints.headings} "
                    "headings, though the cells join them: a passage on the way is too narrow "
                    "to pass or turn in"
                )
                if self.narrowest is not None:
                    disk = grid_astar(
                        self.standable, here, target, **search,
                        guide=None if self.guide is None else self.guide.for_goal(target),
                    )  # fmt: skip
                    message += (
                        f"; the narrowest place on the disk's way: {self.narrowest(disk.cells)}"
                    )
                raise BodyBlockedError(message) from exc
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
        headings, bins = None, 0
        if self.footprints is not None:
            headings, bins = np.concatenate(heads), self.footprints.headings
        return GlobalPlan(
            np.concatenate(cells), np.concatenate(segs), cost, expansions, partial, headings, bins,
            back,
        )  # fmt: skip
