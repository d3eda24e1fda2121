"""`[[scan]]` entries: a point cloud (LiDAR, photogrammetry) straight to occupied voxels, and
the surface the robot's feet stand on.

Points are read (hyperguider.scene._scan_formats: PLY, XYZ-like text, LAS/LAZ, E57, PCD,
OctoMap, PointCloud2 in ROS 2 bags and MCAP), placed like a mesh
(hyperguider.scene._placement), cropped in height, thinned of outliers (a statistical filter
on the voxels the points fall in: a voxel whose mean distance to its k nearest occupied
voxels is more than `outlier_std` standard deviations above the scan's mean is dropped with
its points), optionally splatted sideways over `point_radius`, and counted per voxel; a voxel
with at least `min_points` points is occupied, and small holes in a floor (a free voxel
between occupied ones on 3 of its 4 sides) are filled, as a foot would otherwise fall
through them.

Footholds need a surface, and a scan has none: each occupied voxel becomes a box whose top
face sits at the mean height of its points (so a floor is where the points say, not up to
half a voxel off), and only the faces that look onto free voxels are kept. The local
planner's vertical ray casts (planning.footholds) then find the floor on those tops, the
collision checker sees the boxes, and voxelizing the mesh again gives back exactly these
voxels: the boxes sit on the planning grid's voxels (x and y cut at multiples of the voxel
size, z centred on them, as planning.world lays its grid out) shrunk by a hair, so no face
touches a free neighbour. (Tops reach a hair into occupied neighbours so that a foot on a
voxel boundary finds the floor.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from hyperguider.scene._meshfile import resolve_file
from hyperguider.scene._placement import apply, placement_matrix
from hyperguider.scene._scan_formats import SCAN_SUFFIXES, is_bag_folder, read_cloud, read_points
from hyperguider.scene._schema import Context

_SHRINK = 1e-3
"""Boxes are this many voxels inside their voxel on every side (the voxelizer grows by 1e-6)."""


@dataclass(frozen=True)
class Binned:
    """Points counted per voxel."""

    keys: np.ndarray
    """(M, 3) int64 voxel keys: voxel (i, j, k) spans x in [i, i+1) * voxel, y likewise, z in
    [k - 1/2, k + 1/2) * voxel."""
    counts: np.ndarray
    """(M,) points in each voxel."""
    heights: np.ndarray
    """(M,) mean point height in each voxel."""
    centroids: np.ndarray
    """(M, 3) mean point of each voxel."""
    inverse: np.ndarray
    """(N,) the voxel of each point (of each splatted copy with a radius)."""
    spread: np.ndarray | None = None
    """(M,) sum of squared point heights about the voxel's mean (for a surface's noise)."""


def _linear(keys: np.ndarray) -> np.ndarray:
    """Row-major int64 index of keys within their bounding box grown by one voxel each side
    (so that a neighbour offset never wraps onto another row)."""
    lo = keys.min(axis=0) - 1
    dims = keys.max(axis=0) - lo + 2
    return (keys - lo) @ np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)


def bin_points(points: np.ndarray, voxel: float, radius: float = 0.0) -> Binned:
    """Count points per voxel; with `radius`, each point also counts for the voxels whose
    centres lie within that horizontal distance of it."""
    keys = np.empty((len(points), 3), dtype=np.int64)
    keys[:, :2] = np.floor(points[:, :2] / voxel)
    keys[:, 2] = np.floor(points[:, 2] / voxel + 0.5)
    pts = points
    if radius > 0:
        r = int(np.ceil(radius / voxel))
        d = np.arange(-r, r + 1)
        di, dj = np.meshgrid(d, d, indexing="ij")
        near = np.hypot(di, dj) * voxel <= radius + 1e-9
        offsets = np.stack([di[near], dj[near], np.zeros(int(near.sum()), int)], axis=1)
        keys = (keys[None] + offsets[:, None]).reshape(-1, 3)
        pts = np.tile(points, (len(offsets), 1))
    _, first, inverse, counts = np.unique(
        _linear(keys), return_index=True, return_inverse=True, return_counts=True
    )
    inverse = inverse.reshape(-1)
    sums = np.stack([np.bincount(inverse, weights=pts[:, a]) for a in range(3)], axis=1)
    centroids = sums / counts[:, None]
    dz = pts[:, 2] - centroids[inverse, 2]
    spread = np.bincount(inverse, weights=dz * dz)
    return Binned(keys[first], counts, centroids[:, 2].copy(), centroids, inverse, spread)


_THIN = 0.3
"""A run of voxels in a column whose points' height spread (standard deviation) is under this
many voxels is one noisy surface (a floor, a step's tread), not a stack of things."""
_THIN_RUN = 3
"""Longest run of vertically adjacent voxels that can be one noisy surface (±1 voxel)."""


def snap_surfaces(binned: Binned, voxel: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Keys, counts and mean heights with each noisy surface in one voxel per column.

    A scanned floor's noise spreads its points across a voxel boundary: with 1 cm noise a
    few points of a floor at z = 0 fall in the voxel above (from 2.5 cm), enough to occupy
    it, and the floor grows one-voxel bumps a leg catches on. Here each run of at most
    `_THIN_RUN` vertically adjacent voxels of a column whose points together spread less than
    `_THIN` voxels (a surface, not a wall or a stack) becomes the one voxel holding the
    points' mean, at that mean height, then smoothed over its side neighbours of the same
    surface (`_smooth_tops`). A real step keeps its tread: its points' mean is its height,
    whichever voxels its noise touched; a wall's column is a long run and is kept."""
    keys, counts, heights = binned.keys, binned.counts, binned.heights
    spread = binned.spread if binned.spread is not None else np.zeros(len(keys))
    order = np.lexsort((keys[:, 2], keys[:, 1], keys[:, 0]))
    k, n, h, ss = keys[order], counts[order].astype(float), heights[order], spread[order]
    new_run = np.ones(len(k), bool)
    new_run[1:] = np.any(k[1:, :2] != k[:-1, :2], axis=1) | (k[1:, 2] != k[:-1, 2] + 1)
    run = np.cumsum(new_run) - 1
    total = np.bincount(run, weights=n)
    mean = np.bincount(run, weights=n * h) / total
    # Within-voxel spread plus the spread of the voxels' means about the run's mean.
    sq = np.bincount(run, weights=ss) + np.bincount(run, weights=n * (h - mean[run]) ** 2)
    var = sq / total
    length = np.bincount(run)
    surface = (length <= _THIN_RUN) & (np.sqrt(var) < _THIN * voxel)
    thin = surface & (length > 1)
    keep = ~thin[run] | new_run
    kk, nn, hh = k[keep].copy(), n[keep], h[keep].copy()
    r = run[keep]
    snap = thin[r]
    kk[snap, 2] = np.floor(mean[r[snap]] / voxel + 0.5).astype(np.int64)
    nn = np.where(snap, total[r], nn)
    hh[snap] = mean[r[snap]]
    return kk, nn.astype(np.int64), _smooth_tops(kk, nn, hh, surface[r], _THIN * voxel)


def _smooth_tops(keys, counts, heights, surface, near: float) -> np.ndarray:
    """Each surface voxel's height as the point-weighted mean over itself and its 8 side
    neighbours in the same layer that are surface too and within `near` of its height: a
    sparse scan puts 2-3 points in a floor voxel, whose mean alone is off by the noise, while
    a step (a different layer, or a height more than `near` away) is not blended."""
    lin = _linear(keys)
    order = np.argsort(lin)
    sorted_lin = lin[order]
    lo = keys.min(axis=0) - 1
    dims = keys.max(axis=0) - lo + 2
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    idx = np.flatnonzero(surface)
    w, wh = counts[idx].astype(float), (counts[idx] * heights[idx]).astype(float)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di == 0 and dj == 0:
                continue
            q = lin[idx] + di * strides[0] + dj * strides[1]
            at = np.minimum(np.searchsorted(sorted_lin, q), len(lin) - 1)
            hit = sorted_lin[at] == q
            nb = order[at]
            ok = hit & surface[nb] & (np.abs(heights[nb] - heights[idx]) < near)
            w += np.where(ok, counts[nb], 0)
            wh += np.where(ok, counts[nb] * heights[nb], 0.0)
    out = heights.copy()
    out[idx] = wh / w
    return out


def voxel_outliers(binned: Binned, k: int, std: float) -> np.ndarray:
    """True for the voxels the statistical filter drops: a voxel whose centroid's mean
    distance to the k nearest other voxels' centroids is more than `std` standard deviations
    above the mean over the scan. Run on voxels, not points, it costs the same for a scan of
    ten million points as for one of a hundred thousand over the same site."""
    c = binned.centroids
    if k <= 0 or len(c) <= k:
        return np.zeros(len(c), dtype=bool)
    dist, _ = cKDTree(c).query(c, k=k + 1, workers=-1)
    mean = dist[:, 1:].mean(axis=1)
    return mean > mean.mean() + std * mean.std()


_SIDE = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=np.int64)


def fill_holes(keys: np.ndarray, heights: np.ndarray, passes: int = 2):
    """Occupy each free voxel with at least 3 of its 4 side neighbours occupied in the same
    layer (a gap in a sparsely scanned floor, where a foot would fall through), at their
    mean height; `passes` rounds close holes up to about 2 x `passes` voxels across."""
    for _ in range(passes):
        near = (keys[None] + _SIDE[:, None]).reshape(-1, 3)
        both = np.concatenate([keys, near])
        lin = _linear(both)
        have, cand = lin[: len(keys)], lin[len(keys) :]
        uniq, first, inverse, count = np.unique(
            cand, return_index=True, return_inverse=True, return_counts=True
        )
        zsum = np.bincount(inverse.reshape(-1), weights=np.tile(heights, 4))
        new = (count >= 3) & ~np.isin(uniq, have)
        if not new.any():
            break
        keys = np.concatenate([keys, near[first[new]]])
        heights = np.concatenate([heights, (zsum / count)[new]])
    return keys, heights


def voxel_surface(keys: np.ndarray, heights: np.ndarray, voxel: float, subset=None):
    """The boxes of occupied voxels `keys` as one mesh (faces onto free voxels only); each
    box's top at its mean point height, or the voxel's top when the voxel above is occupied.
    `subset` (bool mask) builds the faces of those voxels only, with neighbours from all."""
    lo = keys.min(axis=0) - 1
    dims = keys.max(axis=0) - lo + 2
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    lin = _linear(keys)
    order = np.sort(lin)

    def occupied(offset: np.ndarray) -> np.ndarray:
        q = lin + int(offset @ strides)
        at = np.searchsorted(order, q)
        return (at < len(order)) & (order[np.minimum(at, len(order) - 1)] == q)

    e = _SHRINK * voxel
    x0, y0 = keys[:, 0] * voxel + e, keys[:, 1] * voxel + e
    x1, y1 = x0 + voxel - 2 * e, y0 + voxel - 2 * e
    zb = (keys[:, 2] - 0.5) * voxel + e
    ztop = (keys[:, 2] + 0.5) * voxel - e
    above = occupied(np.array([0, 0, 1]))
    zt = np.where(above, ztop, np.clip(heights, zb + 0.1 * voxel, ztop))
    sides = {
        "+x": occupied(np.array([1, 0, 0])),
        "-x": occupied(np.array([-1, 0, 0])),
        "+y": occupied(np.array([0, 1, 0])),
        "-y": occupied(np.array([0, -1, 0])),
        "-z": occupied(np.array([0, 0, -1])),
    }
    enclosed = above & np.logical_and.reduce(list(sides.values()))
    # Tops reach a hair into occupied side neighbours, so that a foot on the line between two
    # voxels (x = 0.5 m exactly) still finds a floor; that neighbour is occupied anyway.
    # A top reaching into both an x and a y neighbour also touches their diagonal voxel, so
    # it reaches in y only where that diagonal is occupied too.
    xm, xp = sides["-x"], sides["+x"]
    diag = {(a, b): occupied(np.array([a, b, 0])) for a in (-1, 1) for b in (-1, 1)}
    ym = sides["-y"] & ~(xm & ~diag[-1, -1]) & ~(xp & ~diag[1, -1])
    yp = sides["+y"] & ~(xm & ~diag[-1, 1]) & ~(xp & ~diag[1, 1])
    tx0, tx1 = np.where(xm, x0 - 2 * e, x0), np.where(xp, x1 + 2 * e, x1)
    ty0, ty1 = np.where(ym, y0 - 2 * e, y0), np.where(yp, y1 + 2 * e, y1)
    corners = {
        "+z": ((tx0, ty0, zt), (tx1, ty0, zt), (tx1, ty1, zt), (tx0, ty1, zt)),
        "-z": ((x0, y1, zb), (x1, y1, zb), (x1, y0, zb), (x0, y0, zb)),
        "+x": ((x1, y0, zb), (x1, y1, zb), (x1, y1, zt), (x1, y0, zt)),
        "-x": ((x0, y1, zb), (x0, y0, zb), (x0, y0, zt), (x0, y1, zt)),
        "+y": ((x1, y1, zb), (x0, y1, zb), (x0, y1, zt), (x1, y1, zt)),
        "-y": ((x0, y0, zb), (x1, y0, zb), (x1, y0, zt), (x0, y0, zt)),
    }
    # A voxel with no free neighbour keeps its top anyway, so that it is voxelized again.
    need = {"+z": ~above | enclosed, **{k: ~v for k, v in sides.items()}}
    mine = np.ones(len(keys), bool) if subset is None else np.asarray(subset, bool)
    quads = []
    for face, (a, b, c, d) in corners.items():
        m = need[face] & mine
        quads.append(
            np.stack([np.stack([q[0][m], q[1][m], q[2][m]], axis=1) for q in (a, b, c, d)], 1)
        )
    quads = np.concatenate(quads)
    verts = quads.reshape(-1, 3)
    base = np.arange(len(quads))[:, None] * 4
    faces = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return trimesh.Trimesh(verts, faces, process=False)


def region_terrains(keys: np.ndarray, voxel: float, regions: list[dict], default: str) -> list:
    """The terrain name of each voxel: the last region holding its centre, else `default`."""
    names = np.full(len(keys), default, dtype=object)
    centre = np.column_stack([(keys[:, :2] + 0.5) * voxel, keys[:, 2] * voxel])
    for r in regions:
        inside = np.all((centre[:, :2] >= r["min"]) & (centre[:, :2] <= r["max"]), axis=1)
        if r["z"] is not None:
            inside &= (centre[:, 2] >= r["z"][0]) & (centre[:, 2] <= r["z"][1])
        names[inside] = r["terrain"]
    return list(names)


def import_scan(
    ctx: Context,
    path: str,
    e: dict,
    base_dir: Path | None,
    voxel: float,
    terrain: Callable[[str, str], str],
) -> list[tuple[str, trimesh.Trimesh, str, dict]]:
    """The scan's surface meshes, one per terrain class: (name suffix, mesh, terrain, info).
    The default terrain's mesh has suffix "", a region's "/<terrain>"."""
    file = resolve_file(ctx, path, e["file"], base_dir, "scan", folder=True)
    if file.suffix.lower() not in SCAN_SUFFIXES and not is_bag_folder(file):
        raise ctx.error(
            f"{path}.file",
            f"{file.name}: not a point cloud ({', '.join(SCAN_SUFFIXES)} or a ROS 2 bag folder)",
        )
    raw, source = read_cloud(ctx, path, file, e, voxel)
    if raw.ndim != 2 or raw.shape[1] != 3 or len(raw) == 0:
        raise ctx.error(f"{path}.file", f"{file} holds no points")
    finite = np.all(np.isfinite(raw), axis=1)
    pts = apply(raw[finite], placement_matrix(e))
    info = {
        "kind": "scan",
        "file": str(file),
        **source,
        "points": len(raw),
        "non_finite": int((~finite).sum()),
        "up_axis": e["up_axis"],
        "scale": tuple(e["scale"]),
        "rpy_deg": tuple(e["rpy_deg"]),
    }
    if e["crop_z"] is not None:
        zlo, zhi = e["crop_z"]
        if not zlo < zhi:
            raise ctx.error(f"{path}.crop_z", f"needs zmin < zmax, got {e['crop_z']}")
        inside = (pts[:, 2] >= zlo) & (pts[:, 2] <= zhi)
        info["cropped"] = int((~inside).sum())
        pts = pts[inside]
        if len(pts) == 0:
            raise ctx.error(f"{path}.crop_z", f"no point of {file.name} lies in {e['crop_z']}")
    binned = bin_points(pts, voxel)
    drop = voxel_outliers(binned, e["outlier_neighbors"], e["outlier_std"])
    keep = ~drop[binned.inverse]
    info["outliers"] = int((~keep).sum())
    pts = pts[keep]
    if len(pts) == 0:
        raise ctx.error(
            f"{path}.file", f"no points of {file.name} are left after crop_z and outlier removal"
        )
    if e["point_radius"] > 0 or drop.any():
        binned = bin_points(pts, voxel, e["point_radius"])
    keys, counts, heights = binned.keys, binned.counts, binned.heights
    if e["snap_surfaces"]:
        n = len(keys)
        keys, counts, heights = snap_surfaces(binned, voxel)
        info["snapped_voxels"] = n - len(keys)
    dense = counts >= e["min_points"]
    keys, heights, sparse = keys[dense], heights[dense], int((~dense).sum())
    if len(keys) == 0:
        raise ctx.error(f"{path}.min_points", f"no voxel holds {e['min_points']} points")
    filled = 0
    if e["fill_holes"]:
        n = len(keys)
        keys, heights = fill_holes(keys, heights)
        filled = len(keys) - n
    info.update(
        kept=len(pts), voxels=len(keys), sparse_voxels=sparse, filled=filled, voxel_size=voxel
    )
    for i, r in enumerate(e["regions"]):
        terrain(f"{path}.regions[{i}].terrain", r["terrain"])
    names = np.array(region_terrains(keys, voxel, e["regions"], e["terrain"]), dtype=object)
    out = []
    for t in dict.fromkeys(names.tolist()):
        mask = names == t
        mesh = voxel_surface(keys, heights, voxel, subset=mask)
        suffix = "" if t == e["terrain"] else f"/{t}"
        out.append((suffix, mesh, t, {**info, "terrain_voxels": int(mask.sum())}))
    return out


__all__ = [
    "SCAN_SUFFIXES",
    "Binned",
    "bin_points",
    "fill_holes",
    "import_scan",
    "read_points",
    "snap_surfaces",
    "voxel_outliers",
    "voxel_surface",
]
