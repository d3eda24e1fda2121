"""The body's heading masks per cell, for the numba kernel of `heading_astar`.

A cell's mask has bit h set where the body's footprint at heading h (`mapping.footprint`:
stance rectangle over the swing band, trunk box over its own band) is free of occupied
voxels. Masks are computed once per cell and search, when first asked for, and kept in the
per-thread `parent` buffer of `grid_astar` (int32, indexed by flat cell), the cell's `state`
entry stamped with the search's generation so nothing needs clearing between searches.
"""

from __future__ import annotations

import numba as nb
import numpy as np

UNQUEUED = 0xFFFFFFFF
"""Low half of a cell's state once its mask is known (the backward search keeps its own
table; this only says "seen")."""


@nb.njit(cache=True, nogil=True, inline="always")
def _bands(occ, i, j, k, rise_n, above_n, trunk_lo):
    """(lowest stance layer, lowest trunk layer, top layer) checked around trunk cell (i, j, k)."""
    nz = occ.shape[2]
    below = -1
    for z in range(k - 1, -1, -1):
        if occ[i, j, z]:
            below = z
            break
    return min(below + 1 + rise_n, k), max(k - trunk_lo, 0), min(k + above_n, nz - 1)


@nb.njit(cache=True, nogil=True)
def _free(occ, i, j, offs, lo_row, hi_row, lo_s, lo_t, hi):
    """Whether the footprint rows offs[lo_row:hi_row] (di, dj, kind) around column (i, j) are
    free over their bands; columns outside the grid count as free, as in the standable map.
    Kind 2 (the union mask) checks both bands."""
    nx, ny, _ = occ.shape
    for r in range(lo_row, hi_row):
        a = i + offs[r, 0]
        b = j + offs[r, 1]
        if a < 0 or a >= nx or b < 0 or b >= ny:
            continue
        kind = offs[r, 2]
        lo = lo_s if kind == 0 else (lo_t if kind == 1 else min(lo_s, lo_t))
        for z in range(lo, hi + 1):
            if occ[a, b, z]:
                return False
    return True


@nb.njit(cache=True, nogil=True)
def fits(occ, i, j, k, offs, lo_row, hi_row, rise_n, above_n, trunk_lo):
    """Whether the footprint rows offs[lo_row:hi_row] (di, dj, kind) around trunk cell
    (i, j, k) are free of occupied voxels over their bands (see `mapping.footprint`)."""
    lo_s, lo_t, hi = _bands(occ, i, j, k, rise_n, above_n, trunk_lo)
    return _free(occ, i, j, offs, lo_row, hi_row, lo_s, lo_t, hi)


@nb.njit(cache=True, nogil=True)
def _mask(occ, i, j, k, need, union, blocked, rise_n, above_n, trunk_lo):
    """Bit h set where the footprint fits at heading h. One pass over the union of all
    headings' columns notes which are blocked in the stance band and which in the trunk band
    (bit u of word u // 64); heading h fits where none of the columns `need[h]` (stance, trunk
    words) asks for is blocked in its band. In the open nothing is blocked: all headings.
    `blocked` (2, words) uint64 is the search's scratch for those two bit sets."""
    nh = need.shape[0]
    nw = need.shape[2]
    nx, ny, _ = occ.shape
    lo_s, lo_t, hi = _bands(occ, i, j, k, rise_n, above_n, trunk_lo)
    lo = min(lo_s, lo_t)
    bs = blocked[0]
    bt = blocked[1]
    bs[:] = 0
    bt[:] = 0
    any_blocked = False
    for u in range(len(union)):
        a = i + union[u, 0]
        b = j + union[u, 1]
        if a < 0 or a >= nx or b < 0 or b >= ny:
            continue  # outside the grid: free, as in the standable map
        for z in range(hi, lo - 1, -1):  # the highest occupied voxel decides both bands
            if occ[a, b, z]:
                bit = np.uint64(1) << np.uint64(u & 63)
                if z >= lo_s:
                    bs[u >> 6] |= bit
                if z >= lo_t:
                    bt[u >> 6] |= bit
                any_blocked = True
                break
    if not any_blocked:
        return (1 << nh) - 1
    m = 0
    for h in range(nh):
        ok = True
        for w in range(nw):
            if (need[h, 0, w] & bs[w]) != 0 or (need[h, 1, w] & bt[w]) != 0:
                ok = False
                break
        if ok:
            m |= 1 << h
    return m


@nb.njit(cache=True, nogil=True)
def _new_mask(c, occ, plane, nz, fp, bstate, bmask, base):
    """The heading mask of cell c, computed and stamped: `known_mask`'s slow
    path, a call of its own so that the fast path touches no footprint array."""
    need, union, blocked, rise_n, above_n, trunk_lo, s_flat, s_bits = fp
    ci = c // plane
    cj = (c - ci * plane) // nz
    m = _mask(
        occ, ci, cj, c - ci * plane - cj * nz, need, union, blocked, rise_n, above_n, trunk_lo
    )
    if c == s_flat:
        m |= s_bits  # the robot stands there as it is
    bmask[c] = m
    bstate[c] = base + UNQUEUED
    return m


@nb.njit(cache=True, nogil=True, inline="always")
def known_mask(c, occ, plane, nz, fp, bstate, bmask, base):
    """The heading mask of cell c, computed when first asked for."""
    if (bstate[c] >> 32) == (base >> 32):
        return bmask[c]
    return _new_mask(c, occ, plane, nz, fp, bstate, bmask, base)


@nb.njit(cache=True, nogil=True, inline="always")
def run_of(mask, h, nh):
    """(first bin, bits) of the run of consecutive headings of `mask` holding bin h: the body
    turns on the spot only within such a run. A full mask is one run from bin 0."""
    if mask == (1 << nh) - 1:
        return 0, mask
    first = h
    while (mask >> ((first - 1) % nh)) & 1:
        first = (first - 1) % nh
    bits = 0
    b = first
    while (mask >> b) & 1:
        bits |= 1 << b
        b = (b + 1) % nh
    return first, bits


@nb.njit(cache=True, nogil=True, inline="always")
def _starts(mask, nh):
    """Bits where a run of `mask` begins (a full mask has none: one run from bin 0)."""
    full = (1 << nh) - 1
    return mask & ~(((mask << 1) | (mask >> (nh - 1))) & full)


@nb.njit(cache=True, nogil=True, inline="always")
def run_row(c, first, mask, nh, bstate):
    """The backward search's row of (cell c, the run of its `mask` beginning at `first`), -1
    while c has none: a cell's runs get consecutive rows in bin order, the first in the low
    half of c's `bstate` word (UNQUEUED until then), so a node costs no hash probe. c's mask
    must be known in this generation."""
    low = bstate[c] & 0xFFFFFFFF
    if low == UNQUEUED:
        return -1
    s = _starts(mask, nh) & ((1 << first) - 1)
    j = 0
    while s:
        s &= s - 1
        j += 1
    return low + j


@nb.njit(cache=True, nogil=True, inline="always")
def add_runs(c, mask, nh, bstate, base, count):
    """Give cell c (mask known, no rows yet) one row per run of `mask` from row `count`;
    returns the rows in use after it."""
    s = _starts(mask, nh)
    n = 1 if s == 0 else 0
    while s:
        s &= s - 1
        n += 1
    bstate[c] = base + count
    return count + n
