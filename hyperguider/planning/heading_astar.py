"""A global search that knows the body's heading: A* over (cell, heading) nodes.

The position-only search (`grid_astar`) treats the robot as the isotropic disk the standable
map checked; a long body in a narrow or diagonal passage then fails only in the local planner,
one request after another. Here a node is a standable trunk cell and one of
`footprint.HEADINGS` headings, and it is valid only when the body's footprint at that heading
(`mapping.footprint`: stance rectangle over the swing band, trunk box over its own band) is
free in the voxel map, as Nav2's Smac Hybrid-A* and state-lattice planners check a
non-circular footprint per heading bin.

Moves: the 26 neighbour moves keeping the heading, costing ‖a‖ (1 + LATERAL |sin θ| + BACKWARD
max(0, -cos θ)) of the angle θ between the move and the heading (a quadruped walks sideways, but
slower, and backwards slow and blind), plus the action weight; and turning on the spot by one bin,
costing TURN_COST voxels, wherever the body fits at the new heading. The heuristic is the exact
cost-to-go of a relaxed position-only graph, whose moves join two cells only where some heading fits
at both, at the cheapest such heading's cost (`_heading_kernel`): admissible and consistent for any
multipliers (a real move pays at least that, turns >= 0), it knows the passages the body cannot pass
at any heading or cannot carry one heading through, and it is computed lazily by a backward search
from the goal, resumed for each cell the forward search reaches (with a coarse guide, as on large
buildings, that search is guided as the position-only search is, and so approximate).
`weight` > 1 makes it weighted A*; `GlobalPlanner` uses the guide's factor where the grid is guided.
Positional weights enter as in `grid_astar` (heuristic, or with `position_in_cost` the cost of
moves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Unpack

import numpy as np

from hyperguider.errors import NoPathError, PlanningCancelled, PlanningError
from hyperguider.mapping.actions import ACTION_LENGTHS, ACTIONS
from hyperguider.mapping.footprint import HeadingFootprints
from hyperguider.planning import _astar_kernel as _k
from hyperguider.planning import _heading_kernel as _hk
from hyperguider.planning.grid_astar import (
    SearchOptions,
    _buffers,
    _check_grid,
    astar_on,
    prepare_search,
)

TURN_COST = 0.5
"""Cost (voxels) of turning on the spot by one heading bin (22.5° with 16 bins)."""
LATERAL = 0.1
"""Extra cost per unit of |sin| between a move and the heading (sideways: +10 %)."""
BACKWARD = 1.0
"""Extra cost per unit of -cos between a move and the heading, for moves more than 90° off it
(straight back: twice a forward move). Without it a move 180° off the heading cost what the
forward one did, and the plan walked whole routes backwards (apartment-scan living->bedroom1,
office-scan open-office->office2 with go1: 100 % of the moves > 100° off the heading). With 1,
a straight back-up longer than 8 TURN_COST = 4 voxels (20 cm at 5 cm) costs more than turning
around on the spot, so the search turns (on the spot, or in an arc where the body fits), while
a short back-up step, or a longer one where no turn fits, stays possible (finite)."""

BACK_WEIGHT = 1.25
"""On guided grids, the weight of the backward heuristic search on the guide's estimate. It is
weighted A* there, as the position-only search is guided, but heavier than the guide's 1.05:
on the 50 m building the backward search then expands 25-28k (cell, run) nodes instead of
152-159k, with the forward search 8-10k, and the way costs 2.7-4.0 % more than the disk's
(2.1-2.6 % at 1.05); 1.5 and 2.0 starve the forward search of a good estimate (110-146k
expansions). benchmarks/bench_heading.py measures it."""

_CANCEL_POLL = 4096
_TABLE_START = 1 << 14


class BodyBlockedError(NoPathError):
    """The cells join start and goal, but the body's footprint fits at no heading along any
    way between them (a disk of its half-width would pass). `verdict`: the place as an
    impassable verdict (`planning.blocked.blocked_verdict`) where the planner measured one."""

    def __init__(self, message: str, verdict: Any = None) -> None:
        super().__init__(message)
        self.verdict = verdict


@dataclass(frozen=True)
class HeadingPath:
    """A heading-aware global plan: cells, the heading bin at each, and what it cost."""

    cells: np.ndarray
    """(N, 3) int64 voxel indices, start first (a turn on the spot repeats a cell)."""
    headings: np.ndarray
    """(N,) int64 heading bins (yaw = 2π h / bins)."""
    cost: float
    """Sum of move and turn costs (voxels)."""
    expansions: int
    """(cell, heading) nodes the search expanded."""
    heuristic_expansions: int
    """Cells the backward position-only search expanded for the heuristic."""
    partial: bool = False


def move_multipliers(
    headings: int, lateral: float = LATERAL, backward: float = BACKWARD
) -> np.ndarray:
    """(headings, 26) cost of each neighbour move at each heading: ‖a‖ (1 + lateral |sin θ| +
    backward max(0, -cos θ)), θ the angle between the move's horizontal part and the heading
    (vertical moves: ‖a‖). Every entry is >= ‖a‖, which the octile heuristic relies on."""
    yaw = 2 * math.pi * np.arange(headings) / headings
    ax = ACTIONS[:, 0].astype(float)
    ay = ACTIONS[:, 1].astype(float)
    norm = np.hypot(ax, ay)
    with np.errstate(invalid="ignore", divide="ignore"):
        sin = np.abs(np.cos(yaw)[:, None] * ay[None] - np.sin(yaw)[:, None] * ax[None]) / norm
        cos = (np.cos(yaw)[:, None] * ax[None] + np.sin(yaw)[:, None] * ay[None]) / norm
    sin = np.where(norm[None] > 0, sin, 0.0)
    back = np.where(norm[None] > 0, np.maximum(0.0, -cos), 0.0)
    return ACTION_LENGTHS[None, :] * (1.0 + lateral * sin + backward * back)


def heading_of_yaw(yaw: float, headings: int) -> int:
    """The heading bin nearest to a yaw (rad)."""
    return int(round(float(yaw) / (2 * math.pi) * headings)) % headings


def heading_astar(
    traversable: np.ndarray,
    occupied: np.ndarray,
    footprints: HeadingFootprints,
    start: Any,
    goal: Any,
    *,
    start_heading: int | None = None,
    turn_cost: float = TURN_COST,
    lateral: float = LATERAL,
    backward: float = BACKWARD,
    exact_heuristic: bool = True,
    weight: float = 1.0,
    **options: Unpack[SearchOptions],
) -> HeadingPath:
    """Plan from `start` to `goal` (cells) over the standable `traversable` cells with the
    body's footprint checked per heading in `occupied` (same shape). `start_heading`: the
    robot's heading bin at the start (taken as it stands, unchecked); None starts at every bin
    whose footprint fits there. Any heading at the goal will do. The `options` are
    `grid_astar`'s; a `guide` must be the coarse guide field *towards the start*
    (`CoarseGuide.for_goal(start)`), for the backward heuristic search on large grids.
    `exact_heuristic=False` uses the octile distance alone (for tests and benchmarks).
    `weight` > 1 scales the heuristic (weighted A*: fewer expansions, a path at most that
    factor dearer; 1 keeps it optimal). Raises as `grid_astar` does, and `BodyBlockedError`
    when the cells join start and goal but the body fits nowhere along the way."""
    q = prepare_search(traversable, start, goal, options)
    occ = _check_grid(occupied)
    if occ.shape != traversable.shape:
        raise PlanningError(f"occupied has shape {occ.shape}, traversable {traversable.shape}")
    if not isinstance(footprints, HeadingFootprints):
        raise PlanningError(
            f"footprints must be HeadingFootprints, got {type(footprints).__name__}"
        )
    if not all(math.isfinite(v) and v >= 0 for v in (turn_cost, lateral, backward)):
        raise PlanningError(
            "turn_cost, lateral and backward must be finite and >= 0, got "
            f"{turn_cost}, {lateral}, {backward}"
        )
    if not (math.isfinite(weight) and weight >= 1):
        raise PlanningError(f"weight must be a finite number >= 1, got {weight}")
    nh = footprints.headings
    if nh > 28:
        raise PlanningError(f"at most 28 heading bins (a mask is 31 bits), got {nh}")
    if start_heading is not None and not (
        isinstance(start_heading, int | np.integer) and 0 <= start_heading < nh
    ):
        raise PlanningError(
            f"start_heading must be a bin in 0..{nh - 1} or None, got {start_heading!r}"
        )
    occ = np.ascontiguousarray(occ)
    s_flat, t_flat = q.flat(q.start), q.flat(q.goal)
    if start_heading is None:
        starts, s_bits = s_flat * nh + np.arange(nh, dtype=np.int64), 0
    else:
        starts, s_bits = np.array([s_flat * nh + int(start_heading)], np.int64), 1 << start_heading
    union, need = _columns(footprints)
    blocked = np.zeros((2, need.shape[2]), np.uint64)  # the mask's scratch, this search's own
    fp = (need, union, blocked, footprints.rise_n, footprints.above_n, footprints.trunk_lo,
          s_flat, s_bits)  # fmt: skip
    bufs = _buffers(q.n_cells)
    try:
        for corridor in (True, False) if q.guide[4] and exact_heuristic else (False,):
            status, end, expansions, keys, g, parent, bits, back = _hk.search(  # type: ignore[call-arg]  # numba dispatcher
                q.trav, occ, q.dims, fp, starts, t_flat, q.offsets, ACTIONS,
                move_multipliers(nh, lateral, backward), float(turn_cost), bufs.state, bufs.parent,
                bufs.gen, bool(exact_heuristic), float(weight), q.guide, float(BACK_WEIGHT),
                corridor, *q.weights, q.limit, q.cancel, _CANCEL_POLL, _TABLE_START,
            )  # fmt: skip
            if status != _hk.NO_PATH:
                break  # else, in a corridor, try again without
            _next_generation(bufs)
        if status == _hk.NO_PATH:
            _next_generation(bufs)
            joined = astar_on(bufs, q, s_flat, t_flat, weighted=False)[0] == _k.FOUND
    finally:
        bufs.release()
    if status == _hk.CANCELLED:
        raise PlanningCancelled(f"cancelled after {expansions} expansions")
    if status == _hk.NO_PATH:
        if not joined:
            raise NoPathError(
                f"goal {q.goal} is unreachable from start {q.start} on the traversable cells"
            )
        why = " (no heading fits at the start)" if expansions == 0 else ""
        raise BodyBlockedError(
            f"the body's footprint fits at no heading along any way from {q.start} to "
            f"{q.goal}{why} ({expansions} cell-heading states reachable)"
        )
    nodes = _hk.trace(keys, parent, bits, end)
    flat, heading = np.divmod(nodes, nh)
    cells = np.stack(np.unravel_index(flat, traversable.shape), axis=1).astype(np.int64)
    return HeadingPath(
        cells=cells,
        headings=heading.astype(np.int64),
        cost=float(g[_hk._row_or(keys, bits, end)]),
        expansions=int(expansions),
        heuristic_expansions=int(back),
        partial=status == _hk.PARTIAL,
    )


def warm_kernels() -> None:
    """Load (or compile) the search's numba kernels with a plan on a 12 x 12 x 8 grid, with
    the array flags `PlanningWorld` passes (its standable cells writable, its occupied voxels
    a read-only view: numba compiles each combination apart), so
    that a process's first real plan is not charged ~0.3 s for it. `PlanningWorld` runs it
    once per process, on a background thread."""
    from hyperguider.mapping import GridSpec, Standability, standable_cells
    from hyperguider.mapping.footprint import BodyShape, heading_footprints

    spec = GridSpec((0.0, 0.0, 0.0), 0.05, (12, 12, 8))
    occ = np.zeros(spec.shape, bool)
    occ[:, :, 0] = True
    params = Standability(0.1, 0.3, 0.05, 0.05, 0.05)
    std = standable_cells(occ, spec, params)
    box = (-0.1, 0.1, -0.05, 0.05)
    fp = heading_footprints(BodyShape(box, box, -0.05), spec, params)
    cells = np.argwhere(std)
    occ.setflags(write=False)
    heading_astar(std, occ, fp, tuple(cells[0]), tuple(cells[-1]), start_heading=0)


def _columns(footprints: HeadingFootprints) -> tuple[np.ndarray, np.ndarray]:
    """(union, need): the (U, 2) columns (di, dj) some heading's footprint covers, and
    (H, 2, ceil(U / 64)) uint64 words, bit u of need[h, kind] set where heading h's rows of
    that kind (0 stance, 1 trunk) cover column u: one pass over the union per cell then
    gives every heading's fit (`_mask_kernel._mask`)."""
    offs = footprints.offsets
    union, col = np.unique(offs[:, :2], axis=0, return_inverse=True)
    col = col.reshape(-1)
    nh = footprints.headings
    need = np.zeros((nh, 2, (len(union) + 63) // 64), np.uint64)
    heading = np.repeat(np.arange(nh), np.diff(footprints.start))
    np.bitwise_or.at(
        need,
        (heading, offs[:, 2], col // 64),
        np.left_shift(np.uint64(1), (col % 64).astype(np.uint64)),
    )
    return np.ascontiguousarray(union, np.int64), need


def _next_generation(bufs) -> None:
    """Make every cell of `bufs` read as unseen again (what `_buffers` does per call)."""
    bufs.gen += 1
    if bufs.gen > 2**31 - 1:
        bufs.state.fill(0)
        bufs.gen = 1


__all__ = [
    "BACKWARD",
    "LATERAL",
    "BodyBlockedError",
    "TURN_COST",
    "HeadingPath",
    "heading_astar",
    "heading_of_yaw",
    "warm_kernels",
]
