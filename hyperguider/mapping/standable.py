"""Standable cells: the free voxels where the robot's trunk centre may be.

A cell is standable when the trunk fits there and something supports it from below within the
legs' reach (the paper's h_th). Computed for the whole grid with column-wise cumulative
max/min along z (several layers per column, e.g. under a table and on top of it, come out
naturally), and locally after an obstacle edit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy import ndimage

from hyperguider.errors import PlanningError
from hyperguider.mapping.grid import GridSpec
from hyperguider.mapping.threads import in_threads, row_chunks
from hyperguider.mapping.voxels import NO_TERRAIN, Region

_EPS = 1e-9


@dataclass(frozen=True)
class Standability:
    """What the trunk needs around a cell (metres)."""

    h_min: float
    """Lowest allowed height of the trunk centre above the top face of the supporting voxel."""
    h_max: float
    """Highest allowed such height (the paper's maximum standing height h_th)."""
    clearance: float
    """Free space needed straight above the trunk centre."""
    body_radius: float
    """Horizontal half-size of the body envelope (trunk and stance)."""
    rise: float | None = None
    """With a rise, the body disk must be free over the whole height from `rise` above the
    supporting surface (what the feet step over or onto) to `clearance` above the trunk, so
    a low box beside the path is seen; without one, only at the trunk's own height."""

    def __post_init__(self) -> None:
        values = (self.h_min, self.h_max, self.clearance, self.body_radius)
        if self.rise is not None and not (math.isfinite(self.rise) and self.rise >= 0):
            raise PlanningError(f"rise must be a finite number >= 0, got {self.rise}")
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            raise PlanningError(f"standability values must be finite numbers, got {values}")
        if self.h_min < 0 or self.h_max < self.h_min:
            raise PlanningError(
                f"need 0 <= h_min <= h_max, got h_min={self.h_min} h_max={self.h_max}"
            )
        if self.clearance < 0 or self.body_radius < 0:
            raise PlanningError(
                f"clearance and body_radius must be >= 0, got {self.clearance}, {self.body_radius}"
            )


def _reach(spec: GridSpec, params: Standability) -> tuple[int, int, int]:
    """(cells a support may lie below, free cells needed above, footprint radius in cells)."""
    h = spec.voxel_size
    below = int(math.floor(params.h_max / h + 0.5 + _EPS)) + 1
    above = max(int(math.ceil(0.5 + params.clearance / h - _EPS)) - 1, 0)
    radius = int(math.ceil(params.body_radius / h - 0.5 - _EPS)) if params.body_radius else 0
    return below, above, max(radius, 0)


def vertical_reach(spec: GridSpec, params: Standability) -> tuple[int, int]:
    """(cells a support may lie below, free cells needed above) a standable cell."""
    below, above, _ = _reach(spec, params)
    return below, above


def rise_cells(spec: GridSpec, params: Standability) -> int:
    """Layers over the supporting voxel that the body check leaves to the feet (0 without a
    rise): the first layer checked is the first wholly above `rise`."""
    if params.rise is None:
        return 0
    h = spec.voxel_size
    return max(int(math.ceil((params.rise - h / 2) / h - _EPS)), 0)


def _footprint(spec: GridSpec, params: Standability) -> np.ndarray:
    """(2R+1, 2R+1, 1) bool: the cells whose square meets the open disk of body_radius."""
    _, _, r = _reach(spec, params)
    d = np.arange(-r, r + 1, dtype=float)
    gap = np.maximum(np.abs(d) - 0.5, 0) * spec.voxel_size
    dist2 = gap[:, None] ** 2 + gap[None, :] ** 2
    return (dist2 < params.body_radius**2 * (1 - _EPS))[:, :, None]


def _nearest_below(occ: np.ndarray) -> np.ndarray:
    """Index of the highest occupied voxel at or below each cell in its column, -1 if none."""
    k = np.arange(occ.shape[2], dtype=np.int32)
    return np.maximum.accumulate(np.where(occ, k, np.int32(-1)), axis=2)


@nb.njit(cache=True, nogil=True)
def _pack_columns(occ: np.ndarray, bits: np.ndarray, i0: int, i1: int) -> None:
    """Rows i0..i1 of `bits` (nx, ny, words) uint64, zeroed: each column's occupancy as bits
    along z (bit k%64 of word k//64)."""
    _, ny, nz = occ.shape
    for i in range(i0, i1):
        for j in range(ny):
            for k in range(nz):
                if occ[i, j, k]:
                    bits[i, j, k >> 6] |= np.uint64(1) << np.uint64(k & 63)


@nb.njit(cache=True, nogil=True)
def _columns_kernel(
    occ, bits, offsets, h_lo, h_hi, above_n, use_body, use_rise, rise_n, out, i0, i1
):  # fmt: skip
    """Standable cells of `occ` into `out` for rows i0..i1, column by column: the same rules
    as `_block_numpy`, in one pass over each column with the body disk's neighbourhood taken
    as the OR of the neighbouring columns' bit-packed occupancy (`bits`, from
    `_pack_columns`; no dense dilation, no dense int or float temporaries)."""
    nx, ny, nz = occ.shape
    words = bits.shape[2]
    near = np.zeros(words, np.uint64)
    cn = np.zeros(nz + 1, np.int32)
    nxt = np.zeros(nz, np.int32)
    big = nz + above_n + 1
    for i in range(i0, i1):
        for j in range(ny):
            any_occ = False
            for w in range(words):
                if bits[i, j, w] != 0:
                    any_occ = True
            if not any_occ:  # nothing to stand on in this column
                for k in range(nz):
                    out[i, j, k] = False
                continue
            if use_body:
                for w in range(words):
                    near[w] = 0
                for o in range(offsets.shape[0]):
                    a = i + offsets[o, 0]
                    b = j + offsets[o, 1]
                    if 0 <= a < nx and 0 <= b < ny:
                        for w in range(words):
                            near[w] |= bits[a, b, w]
                for k in range(nz):
                    bit = (near[k >> 6] >> np.uint64(k & 63)) & np.uint64(1)
                    cn[k + 1] = cn[k] + np.int32(bit)
            if above_n > 0:
                n = big
                for k in range(nz - 1, -1, -1):
                    if occ[i, j, k]:
                        n = k
                    nxt[k] = n
            below = -1
            for k in range(nz):
                if occ[i, j, k]:
                    below = k
                    out[i, j, k] = False
                    continue
                ok = below >= 0
                if ok:
                    height = k - below - 0.5
                    ok = height >= h_lo and height <= h_hi
                if ok and above_n > 0:
                    ok = nxt[k] > k + above_n
                if ok and use_body:
                    if use_rise:
                        lo = min(below + 1 + rise_n, k)
                        hi = min(k + above_n, nz - 1)
                        ok = cn[hi + 1] - cn[lo] == 0
                    else:
                        ok = cn[k + 1] - cn[k] == 0
                out[i, j, k] = ok


def _block(occ: np.ndarray, spec: GridSpec, params: Standability) -> np.ndarray:
    """Standable cells of a block of voxels (outside the block counts as free, unsupported).

    The numba column kernel; `_block_numpy` is the same rules as whole-array numpy operations
    (the reference the tests and benchmarks/bench_scale.py compare it with): it needs a dense
    dilation and int/float temporaries of 4-8 bytes a cell (+1.5 GiB at 25 m)."""
    h = spec.voxel_size
    _, above_n, _ = _reach(spec, params)
    fp = _footprint(spec, params)[:, :, 0]
    r = fp.shape[0] // 2
    offsets = (np.argwhere(fp) - r).astype(np.int64)
    rise_n = rise_cells(spec, params)
    occ = np.ascontiguousarray(occ).view()
    occ.setflags(write=False)  # read-only always: one kernel build, not one per flag
    out = np.empty(occ.shape, dtype=np.bool_)
    bits = np.zeros((occ.shape[0], occ.shape[1], (occ.shape[2] + 63) >> 6), np.uint64)
    rows = row_chunks(occ.shape[0], occ.size)
    # Each pass is split by rows over threads (the kernels release the GIL); the second
    # reads the neighbouring rows' bits, so it starts once all of them are packed.
    in_threads([lambda a=a, b=b: _pack_columns(occ, bits, a, b) for a, b in rows])
    args = (
        params.h_min / h - _EPS, params.h_max / h + _EPS, int(above_n), params.body_radius > 0,
        params.rise is not None, int(rise_n),
    )  # fmt: skip
    in_threads([lambda a=a, b=b: _columns_kernel(occ, bits, offsets, *args, out, a, b)
                for a, b in rows])  # fmt: skip
    return out


def _block_numpy(occ: np.ndarray, spec: GridSpec, params: Standability) -> np.ndarray:
    """Standable cells of a block of voxels (outside the block counts as free, unsupported)."""
    h = spec.voxel_size
    _, above_n, _ = _reach(spec, params)
    nz = occ.shape[2]
    k = np.arange(nz, dtype=np.int32)
    below = _nearest_below(occ)
    # Height of the cell centre above the supporting top face, in voxels.
    height = k - below - 0.5
    ok = (below >= 0) & (height >= params.h_min / h - _EPS) & (height <= params.h_max / h + _EPS)
    ok &= ~occ
    if above_n > 0:
        big = np.int32(nz + above_n + 1)
        nxt = np.minimum.accumulate(np.where(occ, k, big)[:, :, ::-1], axis=2)[:, :, ::-1]
        ok &= nxt > k + above_n
    if params.body_radius > 0:
        near = ndimage.binary_dilation(occ, structure=_footprint(spec, params))
        if params.rise is None:
            ok &= ~near
        else:
            # Layers from the first one wholly above `rise` over the support up to the
            # trunk's clearance must hold nothing within the body radius.
            rise_n = max(int(math.ceil((params.rise - h / 2) / h - _EPS)), 0)
            count = np.cumsum(near, axis=2, dtype=np.int32)
            lo = np.minimum(below + 1 + rise_n, k[None, None, :])  # never above the trunk
            hi = np.minimum(k + above_n, nz - 1)[None, None, :] + np.zeros_like(lo)
            lo_c = np.clip(lo, 0, nz - 1)
            c_hi = np.take_along_axis(count, hi, axis=2)
            c_lo = np.take_along_axis(count, np.maximum(lo_c - 1, 0), axis=2)
            c_lo = np.where(lo_c > 0, c_lo, 0)
            ok &= (c_hi - c_lo) == 0
    return ok


def _check(occupied: np.ndarray, spec: GridSpec, params: Standability) -> None:
    if not isinstance(params, Standability):
        raise PlanningError(f"expected Standability, got {type(params).__name__}")
    if occupied.shape != spec.shape or occupied.dtype != np.bool_:
        raise PlanningError(
            f"occupied must be a bool array of shape {spec.shape}, got "
            f"{occupied.dtype} {occupied.shape}"
        )


def affected_region(region: Region, spec: GridSpec, params: Standability) -> Region:
    """The cells whose standability can change when voxels in `region` change."""
    below, above, r = _reach(spec, params)
    pad_lo = (r, r, above)
    pad_hi = (r, r, below)
    return tuple(
        slice(max(s.start - a, 0), min(s.stop + b, n))
        for s, a, b, n in zip(region, pad_lo, pad_hi, spec.shape, strict=True)
    )


def standable_cells(
    occupied: np.ndarray,
    spec: GridSpec,
    params: Standability,
    *,
    region: Region | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """(nx, ny, nz) bool: free cells with support h_min..h_max below, clearance above and the
    body disk free around them.

    With `region` (the voxels that changed, e.g. VoxelMap.last_region), only the cells that
    change can affect are recomputed, in place in `out` (the previous full result), which is
    returned; the answer equals a full recompute.
    """
    _check(occupied, spec, params)
    if region is None:
        result = _block(occupied, spec, params)
        if out is not None:
            out[...] = result
            return out
        return result
    if out is None or out.shape != spec.shape or out.dtype != np.bool_:
        raise PlanningError(
            f"a region update needs out: the previous bool result of shape {spec.shape}"
        )
    if len(region) != 3 or not all(isinstance(s, slice) for s in region):
        raise PlanningError(f"region must be three slices, got {region!r}")
    region = tuple(slice(*s.indices(n)[:2]) for s, n in zip(region, spec.shape, strict=True))
    if any(s.start >= s.stop for s in region):
        return out
    target = affected_region(region, spec, params)
    below, above, r = _reach(spec, params)
    source = tuple(
        slice(max(t.start - a, 0), min(t.stop + b, n))
        for t, a, b, n in zip(target, (r, r, below), (r, r, above), spec.shape, strict=True)
    )
    block = _block(occupied[source], spec, params)
    crop = tuple(
        slice(t.start - s.start, t.stop - s.start) for t, s in zip(target, source, strict=True)
    )
    out[target] = block[crop]
    return out


def support_terrain(
    occupied: np.ndarray,
    terrain_ids: np.ndarray,
    spec: GridSpec,
    params: Standability,
    standable: np.ndarray | None = None,
) -> np.ndarray:
    """(nx, ny, nz) uint8: terrain id of the voxel supporting each standable cell, else 255.

    `standable` defaults to standable_cells(occupied, spec, params).
    """
    _check(occupied, spec, params)
    if terrain_ids.shape != spec.shape or terrain_ids.dtype != np.uint8:
        raise PlanningError(f"terrain_ids must be a uint8 array of shape {spec.shape}")
    if standable is None:
        standable = standable_cells(occupied, spec, params)
    elif standable.shape != spec.shape:
        raise PlanningError(f"standable must have shape {spec.shape}")
    out = np.empty(spec.shape, dtype=np.uint8)
    _support_kernel(
        np.ascontiguousarray(occupied), np.ascontiguousarray(terrain_ids),
        np.ascontiguousarray(standable), out,
    )  # fmt: skip
    return out


@nb.njit(cache=True, nogil=True)
def _support_kernel(occ, ids, standable, out):
    """out = terrain id of the highest occupied voxel at or below each standable cell, 255
    elsewhere; one pass per column (a dense int32 'nearest below' array is 4 bytes a cell)."""
    nx, ny, nz = occ.shape
    for i in range(nx):
        for j in range(ny):
            t = np.uint8(NO_TERRAIN)
            for k in range(nz):
                if occ[i, j, k]:
                    t = ids[i, j, k]
                out[i, j, k] = t if standable[i, j, k] else np.uint8(NO_TERRAIN)


def support_prior(
    occupied: np.ndarray,
    terrain_ids: np.ndarray,
    standable: np.ndarray,
    costs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """`terrain_prior_arrays(standable, support_terrain(...), costs)` in one pass over the
    columns, without the dense support-terrain array: (keys (N, 3) int32 in C order, values).

    Terrain ids without a cost, or of 255, add nothing (a scene's terrain ids always have one)."""
    shape = occupied.shape
    if terrain_ids.shape != shape or standable.shape != shape:
        raise PlanningError(f"occupied, terrain ids and standable must share shape {shape}")
    costs = np.asarray(costs, dtype=np.float64)
    lut = np.zeros(256, dtype=np.float64)
    lut[: min(len(costs), NO_TERRAIN)] = costs[:NO_TERRAIN]
    args = (
        np.ascontiguousarray(occupied), np.ascontiguousarray(terrain_ids, dtype=np.uint8),
        np.ascontiguousarray(standable), lut,
    )  # fmt: skip
    n = _prior_kernel(*args, np.empty((0, 3), np.int32), np.empty(0))
    keys, values = np.empty((n, 3), np.int32), np.empty(n)
    _prior_kernel(*args, keys, values)
    return keys, values


@nb.njit(cache=True, nogil=True)
def _prior_kernel(occ, ids, standable, lut, keys, values):
    """Count (keys empty) or write the standable cells whose support has a cost > 0."""
    nx, ny, nz = occ.shape
    fill = keys.shape[0] > 0
    n = 0
    for i in range(nx):
        for j in range(ny):
            c = 0.0
            for k in range(nz):
                if occ[i, j, k]:
                    c = lut[ids[i, j, k]]
                elif c > 0.0 and standable[i, j, k]:
                    if fill:
                        keys[n, 0] = i
                        keys[n, 1] = j
                        keys[n, 2] = k
                        values[n] = c
                    n += 1
    return n
