"""A global search that knows the body's heading: A* over (cell, heading) nodes.

The position-only search (`grid_astar`) treats the robot as the isotropic disk the standable
map checked; a long body in a narrow or diagonal passage then fails only in the local planner,
one request after another. Here a node is a standable trunk cell and one of
`footprint.HEADINGS` headings, and it is valid only when the body's footprint at that heading
(`mapping.footprint`: stance rectangle over the swing band, trunk box over its own band) is
free in the voxel map, as Nav2's Smac Hybrid-A* and state-lattice planners check a
non-circular footprint per heading bin.

Moves: the 26 neighbour moves keeping the heading, costing ‖a‖ (1 + LATERAL |sin|) of the
angle between the move and the heading (a quadruped walks sideways, but slower), plus the
action weight; and turning on the spot by one bin, costing TURN_COST voxels, wherever the body
fits at the new heading. Every cost is at least the position-only cost of the same cells,
so the position-only distance to the goal is an admissible heuristic: a backward search of
`_astar_kernel` from the goal to the start closes the cells around the way with their exact
distance (without a coarse guide; with one, as on large buildings, the guided distance the
position-only search itself uses), and elsewhere the octile distance stands in. `weight`
> 1 makes it weighted A*; `GlobalPlanner` uses the guide's factor where the grid is guided.
Positional weights enter as in `grid_astar` (heuristic, or with `position_in_cost` the cost
of moves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hyperguider.errors import NoPathError, PlanningCancelled, PlanningError
from hyperguider.mapping.actions import ACTION_LENGTHS, ACTIONS
from hyperguider.mapping.footprint import HeadingFootprints
from hyperguider.planning import _astar_kernel as _k
from hyperguider.planning import _heading_kernel as _hk
from hyperguider.planning.grid_astar import (
    _action_tables,
    _buffers,
    _check_cancel,
    _check_cell,
    _check_grid,
    _check_max_expansions,
    _guide_arrays,
    _position_table,
)

TURN_COST = 0.5
"""Cost (voxels) of turning on the spot by one heading bin (22.5° with 16 bins)."""
LATERAL = 0.1
"""Extra cost per unit of |sin| between a move and the heading (sideways: +25 %)."""

_CANCEL_POLL = 4096
_TABLE_START = 1 << 14


class BodyBlockedError(NoPathError):
    """The cells join start and goal, but the body's footprint fits at no heading along any
    way between them (a disk of its half-width would pass)."""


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


def move_multipliers(headings: int, lateral: float = LATERAL) -> np.ndarray:
    """(headings, 26) cost of each neighbour move at each heading: ‖a‖ (1 + lateral |sin θ|),
    θ the angle between the move's horizontal part and the heading (vertical moves: ‖a‖)."""
    yaw = 2 * math.pi * np.arange(headings) / headings
    ax = ACTIONS[:, 0].astype(float)
    ay = ACTIONS[:, 1].astype(float)
    norm = np.hypot(ax, ay)
    with np.errstate(invalid="ignore", divide="ignore"):
        sin = np.abs(np.cos(yaw)[:, None] * ay[None] - np.sin(yaw)[:, None] * ax[None]) / norm
    sin = np.where(norm[None] > 0, sin, 0.0)
    return ACTION_LENGTHS[None, :] * (1.0 + lateral * sin)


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
    action_weights: Any = None,
    position_weights: Any = None,
    max_expansions: int | None = None,
    cancel: np.ndarray | None = None,
    position_in_cost: bool = False,
    guide: tuple[np.ndarray, np.ndarray, int] | None = None,
    turn_cost: float = TURN_COST,
    lateral: float = LATERAL,
    exact_heuristic: bool = True,
    weight: float = 1.0,
) -> HeadingPath:
    """Plan from `start` to `goal` (cells) over the standable `traversable` cells with the
    body's footprint checked per heading in `occupied` (same shape). `start_heading`: the
    robot's heading bin at the start (taken as it stands, unchecked); None starts at every bin
    whose footprint fits there. Any heading at the goal will do. `guide`: a coarse guide
    field *towards the start* (`CoarseGuide.for_goal(start)`) for the backward heuristic
    search on large grids. `exact_heuristic=False` uses the octile distance alone (for tests
    and benchmarks). `weight` > 1 scales the heuristic (weighted A*: fewer expansions, a path
    at most that factor dearer; 1 keeps it optimal). The other arguments are `grid_astar`'s.
    Raises as `grid_astar` does, and `BodyBlockedError` when the cells join start and goal
    but the body fits nowhere along the way."""
    grid = _check_grid(traversable)
    occ = _check_grid(occupied)
    if occ.shape != grid.shape:
        raise PlanningError(f"occupied has shape {occ.shape}, traversable {grid.shape}")
    if not isinstance(footprints, HeadingFootprints):
        raise PlanningError(
            f"footprints must be HeadingFootprints, got {type(footprints).__name__}"
        )
    if not (
        math.isfinite(turn_cost) and turn_cost >= 0 and math.isfinite(lateral) and lateral >= 0
    ):
        raise PlanningError(
            f"turn_cost and lateral must be finite and >= 0, got {turn_cost}, {lateral}"
        )
    if not (math.isfinite(weight) and weight >= 1):
        raise PlanningError(f"weight must be a finite number >= 1, got {weight}")
    shape = grid.shape
    s = _check_cell("start", start, grid)
    t = _check_cell("goal", goal, grid)
    nh = footprints.headings
    if start_heading is not None and not (
        isinstance(start_heading, int | np.integer) and 0 <= start_heading < nh
    ):
        raise PlanningError(
            f"start_heading must be a bin in 0..{nh - 1} or None, got {start_heading!r}"
        )
    limit = _check_max_expansions(max_expansions)
    flag = _check_cancel(cancel)
    dims = np.array(shape, dtype=np.int64)
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    offsets = ACTIONS @ strides
    trav = np.ascontiguousarray(grid).reshape(-1)
    occ = np.ascontiguousarray(occ)
    pos_hash, pos_values, has_pos = _position_table(position_weights, shape, strides)
    act_hash, act_table, has_act = _action_tables(action_weights, shape, strides)
    s_flat = int(np.asarray(s) @ strides)
    t_flat = int(np.asarray(t) @ strides)

    bufs = _buffers(int(np.prod(dims)))
    try:
        back = 0
        if exact_heuristic:
            back = _backward(bufs, trav, occ, dims, offsets, t_flat, s, strides, flag, guide)
        if start_heading is None:
            starts = s_flat * nh + np.arange(nh, dtype=np.int64)
        else:
            starts = np.array([s_flat * nh + int(start_heading)], dtype=np.int64)
        mult = move_multipliers(nh, lateral)
        status, end, expansions, keys, g, parent, bits = _hk.search(
            trav, occ, dims, nh, footprints.offsets, footprints.start, footprints.rise_n,
            footprints.above_n, footprints.trunk_lo, starts, start_heading is None, t_flat,
            offsets, ACTIONS, mult, float(turn_cost), bufs.g, bufs.state, bufs.gen,
            bool(exact_heuristic), float(weight), *pos_hash, pos_values, has_pos,
            bool(position_in_cost), *act_hash, act_table, has_act, limit, flag, _CANCEL_POLL,
            _TABLE_START,
        )  # fmt: skip
    finally:
        bufs.release()
    if status == _hk.CANCELLED:
        raise PlanningCancelled(f"cancelled after {expansions} expansions")
    if status == _hk.NO_PATH:
        why = " (no heading fits at the start)" if expansions == 0 else ""
        raise BodyBlockedError(
            f"the body's footprint fits at no heading along any way from {s} to {t}{why} "
            f"({expansions} cell-heading states reachable)"
        )
    nodes = _hk.trace(keys, parent, bits, end)
    flat, heading = np.divmod(nodes, nh)
    cells = np.stack(np.unravel_index(flat, shape), axis=1).astype(np.int64)
    row = _hk._row(keys, bits, end)
    return HeadingPath(
        cells=cells,
        headings=heading.astype(np.int64),
        cost=float(g[row]),
        expansions=int(expansions),
        heuristic_expansions=int(back),
        partial=status == _hk.PARTIAL,
    )


_NO_HASH = (np.full(1, -1, dtype=np.int64), np.full(1, -1, dtype=np.int32), 0)

EXTEND = 4
"""After the backward search reaches the start (n expansions), it is run again for EXTEND x n
expansions past it, so that the cells beside the way, where the heading search goes round a
body-sized obstacle or turns, have their exact distance too: on octile estimates there the
search floods every heading of every cell nearer than the true cost (10x the expansions on
two-level; on the 50 m building, guided, 20k node expansions with it against over 1M
without)."""


def _backward(bufs, trav, occ, dims, offsets, goal, start, strides, flag, guide) -> int:
    """The heuristic field: a search from `goal` towards `start` on `bufs`, whose closed
    cells hold their exact distance to the goal. Returns its expansions; raises NoPathError
    when the start is unreachable. The second run aims at the start's supporting voxel (never
    traversable, so never reached) and stops after its budget."""
    field = _guide_arrays(guide, tuple(int(v) for v in dims))
    s_flat = int(np.asarray(start) @ strides)

    def run(target: int, budget: int) -> tuple[int, int]:
        status, _, n, bufs.heap = _k.astar_search(
            trav, dims, bufs.g, bufs.parent, bufs.state, bufs.gen, bufs.heap, offsets, ACTIONS,
            ACTION_LENGTHS, goal, target, *_NO_HASH, np.zeros(1), False, False, *_NO_HASH,
            np.zeros((1, 26)), False, budget, flag, _CANCEL_POLL, *field,
        )  # fmt: skip
        if status == _k.CANCELLED:
            raise PlanningCancelled(f"cancelled after {n} heuristic expansions")
        return status, n

    status, first = run(s_flat, np.iinfo(np.int64).max)
    if status == _k.NO_PATH:
        raise NoPathError(
            f"goal {tuple(np.unravel_index(goal, occ.shape))} is unreachable from start "
            f"{start} on the traversable cells"
        )
    i, j, k = start
    below = np.flatnonzero(occ[i, j, :k])
    if EXTEND <= 0 or len(below) == 0:
        return first
    _next_generation(bufs)
    _, more = run(s_flat - (k - int(below[-1])), EXTEND * first)
    return first + more


def _next_generation(bufs) -> None:
    """Make every cell of `bufs` read as unseen again (what `_buffers` does per call)."""
    bufs.gen += 1
    if bufs.gen > 2**31 - 1:
        bufs.state.fill(0)
        bufs.gen = 1

__all__ = [
    "LATERAL",
    "BodyBlockedError",
    "TURN_COST",
    "HeadingPath",
    "heading_astar",
    "heading_of_yaw",
]
