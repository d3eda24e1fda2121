"""The numba kernel behind `grid_astar`: A* over a padded, flattened voxel grid.

Kept apart from the Python wrapper so the wrapper stays readable and the compiled kernel is
cached on disk (`cache=True`) independently of it. Everything here takes plain arrays.

Node state lives in one int32 array `pos` over the padded grid:
  -3  not traversable (incl. the one-voxel padding, which removes bounds checks),
  -2  closed (expanded),
  -1  traversable and not seen yet,
  >=0 the node's slot in the open heap (an indexed binary heap with decrease-key).
`g` and `parent` are only read for nodes that have been seen, so they need no initialisation.
"""

from __future__ import annotations

import numba as nb
import numpy as np

FOUND = 0
NO_PATH = 1
PARTIAL = 2
CANCELLED = 3

NOT_TRAVERSABLE = -3
CLOSED = -2
UNSEEN = -1


@nb.njit(cache=True, nogil=True, inline="always")
def _before(fa: float, ga: float, fb: float, gb: float) -> bool:
    # Order by f, then prefer the larger g (deeper node): fewer expansions on f-ties.
    return fa < fb or (fa == fb and ga > gb)


@nb.njit(cache=True, nogil=True)
def _sift_up(i, heap_node, heap_f, heap_g, pos):
    node = heap_node[i]
    f = heap_f[i]
    gv = heap_g[i]
    while i > 0:
        p = (i - 1) >> 1
        if _before(f, gv, heap_f[p], heap_g[p]):
            heap_node[i] = heap_node[p]
            heap_f[i] = heap_f[p]
            heap_g[i] = heap_g[p]
            pos[heap_node[i]] = i
            i = p
        else:
            break
    heap_node[i] = node
    heap_f[i] = f
    heap_g[i] = gv
    pos[node] = i


@nb.njit(cache=True, nogil=True)
def _sift_down(i, size, heap_node, heap_f, heap_g, pos):
    node = heap_node[i]
    f = heap_f[i]
    gv = heap_g[i]
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        r = c + 1
        if r < size and _before(heap_f[r], heap_g[r], heap_f[c], heap_g[c]):
            c = r
        if _before(heap_f[c], heap_g[c], f, gv):
            heap_node[i] = heap_node[c]
            heap_f[i] = heap_f[c]
            heap_g[i] = heap_g[c]
            pos[heap_node[i]] = i
            i = c
        else:
            break
    heap_node[i] = node
    heap_f[i] = f
    heap_g[i] = gv
    pos[node] = i


@nb.njit(cache=True, nogil=True)
def astar_search(
    pos,  # int32 (P,) node states, see module docstring; modified in place
    g,  # float64 (P,) cost from start (valid where seen)
    parent,  # int32 (P,) predecessor (valid where seen)
    heap_capacity,  # int: at least the number of traversable cells
    offsets,  # int64 (26,) flat index offsets of ACTIONS in the padded grid
    actions,  # int64 (26, 3) ACTIONS
    lengths,  # float64 (26,) ‖a‖
    dims,  # int64 (3,) padded grid shape
    start,  # int: padded flat index
    goal,  # int: padded flat index
    pos_weight,  # float64 (P,) or dummy (1,)
    has_pos_weight,  # bool
    action_row,  # int32 (P,) row of action_table per cell, -1 none; or dummy (1,)
    action_table,  # float64 (m, 26) action weights
    has_action_weight,  # bool
    max_expansions,  # int64
    cancel,  # uint8 (1,): polled every `poll` expansions; non-zero stops the search
    poll,  # int
):
    """Run A*; returns (status, end node, expansions); `end` is the goal or the best partial."""
    heap_node = np.empty(heap_capacity, dtype=np.int32)
    heap_f = np.empty(heap_capacity, dtype=np.float64)
    heap_g = np.empty(heap_capacity, dtype=np.float64)
    plane = dims[1] * dims[2]
    row_len = dims[2]
    gi = goal // plane
    gj = (goal - gi * plane) // row_len
    gk = goal - gi * plane - gj * row_len

    g[start] = 0.0
    parent[start] = -1
    si = start // plane
    sj = (start - si * plane) // row_len
    sk = start - si * plane - sj * row_len
    h0 = np.sqrt(float((gi - si) ** 2 + (gj - sj) ** 2 + (gk - sk) ** 2))
    if has_pos_weight:
        h0 += pos_weight[start]
    heap_node[0] = start
    heap_f[0] = h0
    heap_g[0] = 0.0
    pos[start] = 0
    size = 1

    expansions = 0
    best = start
    best_d2 = (gi - si) ** 2 + (gj - sj) ** 2 + (gk - sk) ** 2
    while size > 0:
        if expansions % poll == 0 and cancel[0] != 0:
            return CANCELLED, start, expansions
        if expansions >= max_expansions:
            return PARTIAL, best, expansions
        # Pop the best open node.
        cur = heap_node[0]
        size -= 1
        if size > 0:
            heap_node[0] = heap_node[size]
            heap_f[0] = heap_f[size]
            heap_g[0] = heap_g[size]
            _sift_down(0, size, heap_node, heap_f, heap_g, pos)
        pos[cur] = CLOSED
        expansions += 1
        if cur == goal:
            return FOUND, goal, expansions

        ci = cur // plane
        cj = (cur - ci * plane) // row_len
        ck = cur - ci * plane - cj * row_len
        d2 = (gi - ci) ** 2 + (gj - cj) ** 2 + (gk - ck) ** 2
        if d2 < best_d2:
            best_d2 = d2
            best = cur
        gcur = g[cur]
        row = -1
        if has_action_weight:
            row = action_row[cur]
        for a in range(26):
            nbr = cur + offsets[a]
            p = pos[nbr]
            if p < UNSEEN:
                continue
            cost = gcur + lengths[a]
            if row >= 0:
                cost += action_table[row, a]
            if p >= 0 and cost >= g[nbr]:
                continue
            di = gi - (ci + actions[a, 0])
            dj = gj - (cj + actions[a, 1])
            dk = gk - (ck + actions[a, 2])
            f = cost + np.sqrt(float(di * di + dj * dj + dk * dk))
            if has_pos_weight:
                f += pos_weight[nbr]
            g[nbr] = cost
            parent[nbr] = cur
            if p == UNSEEN:
                i = size
                size += 1
            else:
                i = p
            heap_node[i] = nbr
            heap_f[i] = f
            heap_g[i] = cost
            _sift_up(i, heap_node, heap_f, heap_g, pos)
    return NO_PATH, start, expansions


@nb.njit(cache=True, nogil=True)
def fill_states(traversable, pos):
    """Fill the padded (nx+2, ny+2, nz+2) state array from the grid; returns the number of
    traversable cells (the heap capacity). One pass, no temporaries."""
    nx, ny, nz = traversable.shape
    count = 0
    for i in range(nx + 2):
        for j in range(ny + 2):
            for k in range(nz + 2):
                inside = 0 < i <= nx and 0 < j <= ny and 0 < k <= nz
                if inside and traversable[i - 1, j - 1, k - 1]:
                    pos[i, j, k] = UNSEEN
                    count += 1
                else:
                    pos[i, j, k] = NOT_TRAVERSABLE
    return count


@nb.njit(cache=True, nogil=True)
def trace_path(parent, end):
    """The chain of padded flat indices from the start to `end`, start first."""
    n = 0
    v = end
    while v != -1:
        n += 1
        v = parent[v]
    out = np.empty(n, dtype=np.int64)
    v = end
    for i in range(n - 1, -1, -1):
        out[i] = v
        v = parent[v]
    return out
