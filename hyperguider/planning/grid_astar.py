"""The global planner (paper IV.A): A* over discrete trunk positions on a voxel grid.

Moves are the 26 neighbour moves of `hyperguider.mapping.actions.ACTIONS`; a move from cell q
with action a costs ‖a‖ + f̂(a, q) (eq. 2, the action weight map), and the heuristic is
‖g − q‖ + ĥ(q) (eq. 1, the positional weight map enters the heuristic, not the edge cost).
Without positional weights the heuristic is consistent and the returned path is optimal; with
them the search is steered away from weighted cells, as the paper intends, at the price of
optimality.

The search itself runs in a numba kernel (`_astar_kernel`) that releases the GIL, so a
planner thread can run it while the UI thread stays responsive, and stop it through `cancel`.

A call costs O(cells visited) + O(weights), not O(grid), because the local planner asks for
many replans on the same grid: the kernel reads `traversable` in place (bounds-checked on the
grid's border cells, no padded copy; a non-C-contiguous array is copied once per call) and
works in buffers each thread keeps between calls (20 bytes a cell of the largest recent grid;
a generation stamp makes them read as unseen without clearing), and weights travel as small
hash tables over the weighted cells instead of dense per-cell tables. Two threads may plan at
once. `traversable` must not be written while a call on it runs.
"""

from __future__ import annotations

import mmap
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from itertools import chain
from typing import Any, TypedDict, Unpack

import numpy as np

from hyperguider.errors import InvalidPoseError, NoPathError, PlanningCancelled, PlanningError
from hyperguider.mapping.actions import ACTION_LENGTHS, ACTIONS
from hyperguider.planning import _astar_kernel as _k

__all__ = ["GridPath", "PlanningCancelled", "SearchOptions", "grid_astar"]

_CANCEL_POLL = 4096
"""Expansions between two reads of the cancel flag (a read costs nothing next to 4096 pops)."""

_MAX_PADDED_CELLS = 2**31 - 1
"""Node indices are int32 in the kernel."""


@dataclass(frozen=True)
class GridPath:
    """A global plan: the cells from start to goal and what it cost to find them."""

    cells: np.ndarray
    """(N, 3) int64 voxel indices, start first, goal last (the best reached cell if partial)."""
    cost: float
    """Sum over the moves of ‖a‖ + action weight, in voxels (the heuristic is not included)."""
    expansions: int
    """Number of cells the search expanded (closed)."""
    partial: bool = False
    """True when `max_expansions` ran out: `cells` ends at the expanded cell nearest the goal."""


class SearchOptions(TypedDict, total=False):
    """The keyword arguments of both global searches (`grid_astar`, `heading_astar`); what
    each means is said in `grid_astar`."""

    action_weights: Any
    position_weights: Any
    max_expansions: int | None
    cancel: np.ndarray | None
    position_in_cost: bool
    guide: tuple[np.ndarray, np.ndarray, int] | None


@dataclass(frozen=True)
class Search:
    """A search's checked inputs in the kernels' form (`prepare_search`)."""

    start: tuple[int, int, int]
    goal: tuple[int, int, int]
    dims: np.ndarray
    strides: np.ndarray
    offsets: np.ndarray
    trav: np.ndarray
    weights: tuple
    """(pos keys, pos rows, pos bits, pos values, has pos, position_in_cost, act keys, act
    rows, act bits, act table, has act): the kernels' weight arguments, in their order."""
    limit: int
    cancel: np.ndarray
    guide: tuple
    """(distances, next cells, coarse shape, factor, use) from `_guide_arrays`."""

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.dims))

    def flat(self, cell: tuple[int, int, int]) -> int:
        return int(np.asarray(cell) @ self.strides)


def prepare_search(
    traversable: Any, start: Any, goal: Any, options: Mapping[str, Any]
) -> Search:
    """Check a search's grid, cells and `SearchOptions` (raising as `grid_astar` documents)
    and put them in the kernels' form: O(weights), not O(grid)."""
    unknown = set(options) - set(SearchOptions.__annotations__)
    if unknown:
        raise TypeError(f"unexpected keyword argument(s) {', '.join(sorted(unknown))}")
    grid = _check_grid(traversable)
    shape = grid.shape
    s = _check_cell("start", start, grid)
    t = _check_cell("goal", goal, grid)
    limit = _check_max_expansions(options.get("max_expansions"))
    flag = _check_cancel(options.get("cancel"))
    dims = np.array(shape, dtype=np.int64)
    if int(np.prod(dims + 2)) > _MAX_PADDED_CELLS:
        raise PlanningError(f"grid of shape {shape} is too large for the planner (2^31 cells)")
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    pos_hash, pos_values, has_pos = _position_table(options.get("position_weights"), shape, strides)
    act_hash, act_table, has_act = _action_tables(options.get("action_weights"), shape, strides)
    in_cost = bool(options.get("position_in_cost", False))
    return Search(
        start=s,
        goal=t,
        dims=dims,
        strides=strides,
        offsets=ACTIONS @ strides,
        # A view for C-contiguous grids (the common case); other layouts are copied once here.
        trav=np.ascontiguousarray(grid).reshape(-1),
        weights=(*pos_hash, pos_values, has_pos, in_cost, *act_hash, act_table, has_act),
        limit=limit,
        cancel=flag,
        guide=_guide_arrays(options.get("guide"), shape),
    )


def grid_astar(
    traversable: np.ndarray, start: Any, goal: Any, **options: Unpack[SearchOptions]
) -> GridPath:
    """Plan on the cells where `traversable` (3D bool) is True, from `start` to `goal` (i, j, k).

    `action_weights`: {((i, j, k), (di, dj, dk)): w} or an object with `to_arrays()` returning
    ((N, 4) int keys (i, j, k, action index), (N,) values); extra cost of that move from that
    cell. `position_weights`: {(i, j, k): w} or an object whose `to_arrays()` returns ((N, 3)
    int keys, (N,) values); added to the heuristic (the paper's eq. 1), or with
    `position_in_cost` to the cost of every move into the cell. Weights must be finite and
    ≥ 0; weights on cells outside the grid are ignored. `max_expansions`: stop after that many
    expansions and return the best partial path (`partial=True`). `cancel`: a 1-element
    int8/uint8 array read every few thousand expansions; when non-zero the search raises
    `PlanningCancelled`. `guide`: (distances, next cells, factor) from
    `planning.guide.CoarseGuide.for_goal`, path distances to the goal on a grid `factor` times
    coarser; the heuristic becomes the larger of the Euclidean one and the guide's estimate,
    which keeps the search near the corridor a building's walls and stairs allow, at the price
    of exact optimality (see that module).

    Raises `InvalidPoseError` for a start/goal outside the grid or on a blocked cell,
    `NoPathError` when the goal is unreachable and `PlanningError` for malformed inputs.
    """
    q = prepare_search(traversable, start, goal, options)
    bufs = _buffers(q.n_cells)
    try:
        return _run(bufs, q, traversable.shape)
    finally:
        bufs.release()


def _run(bufs, q: Search, shape) -> GridPath:
    """The kernel call and its result, on this thread's buffers."""
    status, end, expansions, bufs.heap = astar_on(bufs, q, q.flat(q.start), q.flat(q.goal))
    if status == _k.CANCELLED:
        raise PlanningCancelled(f"cancelled after {expansions} expansions")
    if status == _k.NO_PATH:
        raise NoPathError(
            f"goal {q.goal} is unreachable from start {q.start} on the traversable cells "
            f"({expansions} cells reachable)"
        )
    flat = _k.trace_path(bufs.parent, end)
    cells = np.stack(np.unravel_index(flat, shape), axis=1).astype(np.int64)
    return GridPath(
        cells=cells,
        cost=float(bufs.g[end]),
        expansions=int(expansions),
        partial=status == _k.PARTIAL,
    )


def astar_on(bufs, q: Search, start: int, goal: int, *, weighted: bool = True, limit=None):
    """`_astar_kernel.astar_search` of `q` between flat cells on `bufs` (without `weighted`:
    no weights, as for a connectivity check; `limit`: another expansion budget)."""
    weights = q.weights if weighted else (*_NO_HASH, np.zeros(1), False, False, *_NO_HASH,
                                          np.zeros((1, 26)), False)  # fmt: skip
    return _k.astar_search(
        q.trav, q.dims, bufs.g, bufs.parent, bufs.state, bufs.gen, bufs.heap, q.offsets,
        ACTIONS, ACTION_LENGTHS, start, goal, *weights, q.limit if limit is None else limit,
        q.cancel, _CANCEL_POLL, *q.guide,
    )  # fmt: skip


_SPARSE_BYTES = 1 << 26
"""Buffers at least this large (64 MiB: a grid of ~8M cells) live in anonymous mappings whose
pages are handed back after every search (`_Buffers.release`)."""


def _sparse_zeros(n: int, dtype) -> tuple[np.ndarray, mmap.mmap | None]:
    """A zeroed array and, when it is large, the anonymous mapping under it, in 4 KiB pages
    (numpy asks for huge pages on large arrays) that `release` can hand back."""
    size = max(int(n) * np.dtype(dtype).itemsize, 1)
    if size < _SPARSE_BYTES:
        return np.zeros(n, dtype=dtype), None
    buf = mmap.mmap(-1, size)
    if hasattr(mmap, "MADV_NOHUGEPAGE"):
        buf.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(buf, dtype=dtype, count=n), buf


class _Buffers:
    """One thread's reusable search state (see `_astar_kernel`): per-cell g, parent and a
    packed visit stamp / heap slot (20 bytes a cell), plus the open heap. A search writes only
    the cells it reaches; the generation number `gen` makes all earlier writes read as unseen."""

    def __init__(self, n_cells: int) -> None:
        self.g, g_map = _sparse_zeros(n_cells, np.float64)
        self.parent, p_map = _sparse_zeros(n_cells, np.int32)
        self.state, s_map = _sparse_zeros(n_cells, np.int64)
        self._maps = [m for m in (g_map, p_map, s_map) if m is not None]
        self.gen = 0
        self.heap = np.empty(3 * _HEAP_START, dtype=np.float64)

    def release(self) -> None:
        """Hand the touched pages of large buffers back to the system (they read as zeros
        afterwards, which the generation stamp takes as unseen). Searches from many places on
        a 50 m building otherwise leave all 2.6 GiB of a thread's buffers resident."""
        if hasattr(mmap, "MADV_DONTNEED"):
            for m in self._maps:
                m.madvise(mmap.MADV_DONTNEED)


def _guide_arrays(
    guide: tuple[np.ndarray, np.ndarray, int] | None, shape: tuple[int, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, bool]:
    """(flat distances, flat next cells, coarse shape, factor, use) for the kernel; dummies
    without a guide."""
    if guide is None:
        return np.zeros(1), np.full(1, -1, np.int32), np.ones(3, dtype=np.int64), 1, False
    try:
        table, nxt, factor = guide
        factor = int(factor)
    except (TypeError, ValueError):
        raise PlanningError("guide must be (distances, next cells, factor)") from None
    want = tuple(-(-n // max(factor, 1)) for n in shape)
    ok = (
        factor >= 1
        and isinstance(table, np.ndarray)
        and table.shape == want
        and table.dtype == np.float64
        and isinstance(nxt, np.ndarray)
        and nxt.shape == want
        and nxt.dtype == np.int32
    )
    if not ok:
        raise PlanningError(
            f"guide must be float64 distances and int32 next cells of shape {want} for a grid "
            f"of shape {shape}, got {getattr(table, 'shape', type(table))} and factor {factor}"
        )
    flat = np.ascontiguousarray(table).reshape(-1)
    return flat, np.ascontiguousarray(nxt).reshape(-1), np.array(want, np.int64), factor, True


_HEAP_START = 4096
"""Initial open-heap capacity; the kernel doubles it when full and the thread keeps it."""

_local = threading.local()


def _buffers(n_cells: int) -> _Buffers:
    """This thread's buffers, reallocated when the grid has more cells than they hold or
    fewer than a quarter of it (so one huge grid does not pin memory forever); the
    generation is advanced so the search sees every cell as unseen without a clear."""
    bufs = getattr(_local, "bufs", None)
    if bufs is None or not n_cells <= len(bufs.state) <= 4 * n_cells:
        bufs = _Buffers(n_cells)
        _local.bufs = bufs
    bufs.gen += 1
    if bufs.gen > _MAX_GEN:  # wrapped: clear once every 2^31 - 1 searches
        bufs.state.fill(0)
        bufs.gen = 1
    return bufs


_MAX_GEN = 2**31 - 1


def _check_grid(traversable: Any) -> np.ndarray:
    if not isinstance(traversable, np.ndarray):
        raise PlanningError(
            f"traversable must be a numpy bool array, got {type(traversable).__name__}"
        )
    if traversable.ndim != 3:
        raise PlanningError(
            f"traversable must be 3D, got {traversable.ndim}D with shape {traversable.shape}"
        )
    if traversable.dtype != np.bool_:
        raise PlanningError(f"traversable must have dtype bool, got {traversable.dtype}")
    return traversable


def _check_cell(name: str, cell: Any, grid: np.ndarray) -> tuple[int, int, int]:
    arr = np.asarray(cell)
    if arr.shape != (3,) or not np.issubdtype(arr.dtype, np.integer):
        raise InvalidPoseError(f"{name} must be three integers (i, j, k), got {cell!r}")
    idx = tuple(int(v) for v in arr)
    if any(v < 0 or v >= n for v, n in zip(idx, grid.shape, strict=True)):
        raise InvalidPoseError(f"{name} {idx} is outside the grid of shape {grid.shape}")
    if not grid[idx]:
        raise InvalidPoseError(f"{name} {idx} is not a traversable cell (grid shape {grid.shape})")
    return idx


def _check_max_expansions(max_expansions: int | None) -> int:
    if max_expansions is None:
        return np.iinfo(np.int64).max
    if isinstance(max_expansions, bool) or not isinstance(max_expansions, int | np.integer):
        raise PlanningError(f"max_expansions must be an int or None, got {max_expansions!r}")
    if max_expansions < 1:
        raise PlanningError(f"max_expansions must be at least 1, got {max_expansions}")
    return int(max_expansions)


def _check_cancel(cancel: np.ndarray | None) -> np.ndarray:
    if cancel is None:
        return np.zeros(1, dtype=np.uint8)
    if (
        not isinstance(cancel, np.ndarray)
        or cancel.size != 1
        or cancel.dtype not in (np.int8, np.uint8, np.bool_)
    ):
        raise PlanningError(
            "cancel must be a 1-element int8/uint8 numpy array, got "
            f"{type(cancel).__name__} {getattr(cancel, 'dtype', '')} "
            f"{getattr(cancel, 'shape', '')}"
        )
    # A view, not a copy: another thread sets the flag while the kernel runs.
    return cancel.reshape(1).view(np.uint8)


def _weight_arrays(weights: Any, key_len: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(keys (N, key_len) int64, values (N,) float64) from a mapping or a weight-map object."""
    if hasattr(weights, "to_arrays"):
        keys, values = weights.to_arrays()
        keys = np.asarray(keys)
        values = np.asarray(values, dtype=np.float64)
        if keys.size == 0 and values.size == 0:
            keys = keys.reshape(0, key_len)
        if keys.ndim != 2 or keys.shape[1] != key_len or values.shape != (keys.shape[0],):
            raise PlanningError(
                f"{what}.to_arrays() must return keys (N, {key_len}) and values (N,), got "
                f"{keys.shape} and {values.shape}"
            )
        if not np.issubdtype(keys.dtype, np.integer):
            raise PlanningError(f"{what} keys must be integers, got dtype {keys.dtype}")
        keys = keys.astype(np.int64)
    elif isinstance(weights, Mapping):
        keys = _mapping_keys(weights, key_len, what)
        try:
            values = np.fromiter(weights.values(), dtype=np.float64, count=len(weights))
        except (TypeError, ValueError):
            key, value = next(
                (k, v) for k, v in weights.items() if not isinstance(v, int | float | np.number)
            )
            raise PlanningError(f"{what}[{key!r}] is not a number: {value!r}") from None
    else:
        raise PlanningError(
            f"{what} must be a mapping or a weight map with to_arrays(), "
            f"got {type(weights).__name__}"
        )
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        n = int(np.flatnonzero(bad)[0])
        raise PlanningError(
            f"{what} must be finite and >= 0; key {tuple(int(v) for v in keys[n])} "
            f"has {values[n]} ({int(bad.sum())} bad value(s) in all)"
        )
    return keys, values


_ACTION_OF_CODE = np.full(27, -1, dtype=np.int64)
_ACTION_OF_CODE[(ACTIONS + 1) @ np.array([9, 3, 1])] = np.arange(len(ACTIONS))
"""Action index of a move by its code 9(di+1) + 3(dj+1) + (dk+1); -1 for (0, 0, 0)."""


def _flat_keys(weights: Mapping, want: tuple[int, ...]) -> np.ndarray | None:
    """The keys as an integer array of shape `want` through one flat list of ints (about twice
    as fast as numpy's nested-sequence conversion, which dominated a call with a few thousand
    weights), or None when they are not all well-formed: the caller then takes the slow path
    that names the culprit. Accepts exactly what that path accepts."""
    try:
        if set(map(len, weights)) != {want[1]}:
            return None
        items = chain.from_iterable(weights)
        if len(want) == 3:
            items = list(items)
            if set(map(len, items)) != {3}:
                return None
            items = chain.from_iterable(items)
        flat = np.array(list(items))
    except (TypeError, ValueError):
        return None
    if flat.ndim != 1 or flat.dtype.kind not in "iu" or flat.size != np.prod(want):
        return None
    return flat.reshape(want)


def _mapping_keys(weights: Mapping, key_len: int, what: str) -> np.ndarray:
    """(N, key_len) int64 keys of a weight mapping; action keys end with the action index."""
    if not weights:
        return np.empty((0, key_len), dtype=np.int64)
    want = (len(weights), 3) if key_len == 3 else (len(weights), 2, 3)
    raw = _flat_keys(weights, want)
    if raw is None:
        try:
            raw = np.array(list(weights.keys()))
        except ValueError:  # ragged keys
            raw = None
    if raw is None or raw.shape != want or not np.issubdtype(raw.dtype, np.integer):
        for key in weights:  # find the culprit for the message
            k = np.asarray(key, dtype=object)
            flat = k.reshape(-1) if k.ndim else []
            if k.shape != want[1:] or not all(
                isinstance(v, int | np.integer) and not isinstance(v, bool) for v in flat
            ):
                break
        else:
            key = next(iter(weights))
        form = "(i, j, k)" if key_len == 3 else "((i, j, k), (di, dj, dk))"
        raise PlanningError(f"{what} key {key!r} is not {form} of integers")
    raw = raw.astype(np.int64)
    if key_len == 3:
        return raw
    delta = raw[:, 1]
    code = (np.clip(delta, -1, 1) + 1) @ np.array([9, 3, 1])
    index = _ACTION_OF_CODE[code]
    bad = (np.abs(delta).max(axis=1) > 1) | (index < 0)
    if bad.any():
        n = int(np.flatnonzero(bad)[0])
        raise PlanningError(
            f"{what} key {list(weights)[n]!r}: {tuple(int(v) for v in delta[n])} is not one "
            "of the 26 neighbour moves"
        )
    return np.concatenate([raw[:, 0], index[:, None]], axis=1)


def _inside(cells: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    return np.all((cells >= 0) & (cells < np.asarray(shape)), axis=1)


_NO_HASH = (np.full(1, -1, dtype=np.int64), np.full(1, -1, dtype=np.int32), 0)


def _hashed(flat: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray, int], np.ndarray]:
    """(hash table over the distinct flat cell indices, row of each input key in them)."""
    uniq, rows = np.unique(flat, return_inverse=True)
    table_keys, table_rows = _k.build_hash(uniq)
    return (table_keys, table_rows, int(len(table_keys)).bit_length() - 1), rows.reshape(-1)


def _position_table(
    weights: Any, shape: tuple[int, ...], strides: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray, int], np.ndarray, bool]:
    """ĥ per weighted cell and a hash table from flat cell index to it (or dummies); O(weights),
    not O(grid)."""
    if weights is None:
        return _NO_HASH, np.zeros(1), False
    keys, values = _weight_arrays(weights, 3, "position_weights")
    keep = _inside(keys, shape)
    if not keep.any():
        return _NO_HASH, np.zeros(1), False
    table, rows = _hashed(keys[keep] @ strides)
    # Duplicate keys add up (a prior and a learned weight on the same cell).
    summed = np.bincount(rows, weights=values[keep], minlength=int(rows.max()) + 1)
    return table, summed, True


def _action_tables(
    weights: Any, shape: tuple[int, ...], strides: np.ndarray
) -> tuple[tuple[np.ndarray, np.ndarray, int], np.ndarray, bool]:
    """An (m, 26) table of f̂ over the m cells with action weights and a hash table from flat
    cell index to its row (or dummies); O(weights), not O(grid)."""
    dummy = (_NO_HASH, np.zeros((1, 26)), False)
    if weights is None:
        return dummy
    keys, values = _weight_arrays(weights, 4, "action_weights")
    bad = (keys[:, 3] < 0) | (keys[:, 3] >= len(ACTIONS))
    if bad.any():
        raise PlanningError(
            f"action_weights action index must be in 0..25, got {int(keys[bad][0, 3])}"
        )
    keep = _inside(keys[:, :3], shape)
    if not keep.any():
        return dummy
    keys, values = keys[keep], values[keep]
    hashed, rows = _hashed(keys[:, :3] @ strides)
    table = np.zeros((int(rows.max()) + 1, 26), dtype=np.float64)
    table[rows, keys[:, 3]] = values
    return hashed, table, True
