"""A coarse guide for A* on large grids: path distances to the goal on a 4x coarser grid.

On a building, Euclidean distance is a poor heuristic: with the goal upstairs, A* floods the
whole ground floor before it finds the stairs (2-3 M expansions across a 50 m building at
5 cm). So on large grids the global planner first marks every coarse cell (4 x 4 x 4 fine
cells) that holds a standable cell, computes exact path distances from the goal's coarse cell
over that coarse grid (one exhaustive search, 64x fewer cells, reused by every request with
the same goal on the same map), and lets the fine search use 1.05 x max(octile distance,
4 x coarse distance) as its heuristic (`_astar_kernel.GUIDE_WEIGHT`: weighted A*, which goes
deep along the guided way instead of widening a band of near-ties around it).

What it costs: the coarse grid connects everything the fine one does (any path of fine cells
is a path of coarse cells), so no goal becomes unreachable; but coarse distances may exceed
fine ones by a few coarse cells (a diagonal that the coarse grid takes as two straight
steps), so the heuristic can overestimate by about that much and the path is no longer
guaranteed optimal; the weight adds at most 5 % on top (0.2 % measured on open floors).
benchmarks/bench_scale.py reports the length against the exact search.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mapping.actions import ACTION_LENGTHS, ACTIONS
from ..mapping.threads import in_threads, row_chunks
from . import _astar_kernel as _k

FACTOR = 4
"""Fine cells per coarse cell along each axis."""


@nb.njit(cache=True, nogil=True)
def _mark(fine, factor, lo, hi, coarse):
    """coarse[c] |= any fine cell in it, over the fine index box lo..hi (exclusive)."""
    for i in range(lo[0], hi[0]):
        for j in range(lo[1], hi[1]):
            for k in range(lo[2], hi[2]):
                if fine[i, j, k]:
                    coarse[i // factor, j // factor, k // factor] = True


def coarse_shape(shape: tuple[int, ...], factor: int = FACTOR) -> tuple[int, int, int]:
    return tuple(-(-int(n) // factor) for n in shape)


def coarse_map(standable: np.ndarray, factor: int = FACTOR) -> np.ndarray:
    """(coarse shape) bool: coarse cells that hold at least one standable cell."""
    coarse = np.zeros(coarse_shape(standable.shape, factor), dtype=np.bool_)
    fine = np.ascontiguousarray(standable)
    shape = np.array(fine.shape, np.int64)

    def rows(a: int, b: int) -> None:  # whole coarse rows per thread: no cell shared
        lo, hi = shape * 0, shape.copy()
        lo[0], hi[0] = a * factor, min(b * factor, int(shape[0]))
        _mark(fine, factor, lo, hi, coarse)

    in_threads([lambda a=a, b=b: rows(a, b) for a, b in row_chunks(coarse.shape[0], fine.size)])
    return coarse


def update_coarse_map(
    coarse: np.ndarray, standable: np.ndarray, region, factor: int = FACTOR
) -> None:
    """Bring `coarse` up to date (in place) after the standable cells in `region` changed."""
    clo = np.array([s.start // factor for s in region], np.int64)
    chi = np.array([-(-s.stop // factor) for s in region], np.int64)
    coarse[clo[0] : chi[0], clo[1] : chi[1], clo[2] : chi[2]] = False
    lo = clo * factor
    hi = np.minimum(chi * factor, np.array(standable.shape))
    _mark(np.ascontiguousarray(standable), factor, lo, hi, coarse)


def coarse_distances(
    coarse: np.ndarray, goal_cell, factor: int = FACTOR
) -> tuple[np.ndarray, np.ndarray]:
    """Path distances (coarse voxels, 26 moves of length 1, √2, √3) from the coarse cell
    holding fine cell `goal_cell` to every coarse cell (float64, inf where none), and each
    cell's next coarse cell (flat index) on a shortest way to the goal (int32, -1 for the goal's
    own cell and unreachable ones), both of the coarse shape.

    One exhaustive run of the A* kernel (a consistent heuristic towards a point it never
    reaches leaves every reachable cell closed at its exact distance)."""
    shape = np.array(coarse.shape, dtype=np.int64)
    n = int(np.prod(shape))
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    source = int((np.asarray(goal_cell, dtype=np.int64) // factor) @ strides)
    trav = np.ascontiguousarray(coarse).reshape(-1)
    g = np.empty(n, dtype=np.float64)
    parent = np.empty(n, dtype=np.int32)
    state = np.zeros(n, dtype=np.int64)
    heap = np.empty(3 * 4096, dtype=np.float64)
    _k.astar_search(
        trav, shape, g, parent, state, 1, heap, ACTIONS @ strides, ACTIONS, ACTION_LENGTHS,
        source, -1, *_NO_HASH, np.zeros(1), False, False, *_NO_HASH, np.zeros((1, 26)), False,
        np.iinfo(np.int64).max, np.zeros(1, np.uint8), 1 << 30, np.zeros(1),
        np.full(1, -1, np.int32), np.ones(3, np.int64), 1, False,
    )  # fmt: skip
    seen = (state >> 32) == 1
    dist = np.where(seen, g, np.inf).reshape(coarse.shape)
    nxt = np.where(seen, parent, -1).astype(np.int32).reshape(coarse.shape)
    return dist, nxt


_NO_HASH = (np.full(1, -1, dtype=np.int64), np.full(1, -1, dtype=np.int32), 0)


class CoarseGuide:
    """The coarse map of one standable array and the distance fields of recent goals.

    Owned by one planning world (one thread); `invalidate(region)` after the standable cells
    change there."""

    def __init__(self, standable: np.ndarray, factor: int = FACTOR, keep: int = 4) -> None:
        self.factor = factor
        self._standable = standable
        self._coarse = coarse_map(standable, factor)
        self._fields: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._keep = keep

    def invalidate(self, region) -> None:
        update_coarse_map(self._coarse, self._standable, region, self.factor)
        self._fields.clear()

    def for_goal(self, goal_cell) -> tuple[np.ndarray, np.ndarray, int]:
        """(distances, next cells, factor) for `grid_astar(guide=...)` towards `goal_cell`."""
        key = tuple(int(v) // self.factor for v in goal_cell)
        field = self._fields.get(key)
        if field is None:
            field = coarse_distances(self._coarse, goal_cell, self.factor)
            if len(self._fields) >= self._keep:
                self._fields.pop(next(iter(self._fields)))
            self._fields[key] = field
        return field[0], field[1], self.factor
