"""Conservative surface voxelization of triangle meshes.

Every voxel whose closed box a triangle passes through or touches is occupied, so a thin wall
or a table top can never fall between voxels (trimesh's `voxelized()` samples the surface and
can miss voxels, and takes ~100 s on a 40k-triangle apartment at 5 cm). The test is the exact
triangle/box separating-axis test of Akenine-Möller, run in a numba kernel over the voxels of
each triangle's bounding box that the triangle's plane crosses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np
import trimesh
from scipy import ndimage

from hyperguider.errors import SceneError
from hyperguider.mapping.grid import GridSpec
from hyperguider.mapping.threads import in_threads, weighted_chunks

NO_TERRAIN = 255
"""Terrain id of a voxel that no mesh with a terrain occupies (uint8 maps)."""

Region = tuple[slice, slice, slice]
"""An index sub-box of a grid, as the slices that cut it out of a (nx, ny, nz) array."""

# Half-size of a voxel in grid units, grown by a hair so that a triangle which only touches a
# voxel face is reported despite rounding: the test errs towards occupied.
_HALF = 0.5 + 1e-6


@dataclass
class VoxelGrid:
    """Occupied voxels of a scene on a grid, with the terrain class of each occupied voxel."""

    spec: GridSpec
    """Where voxel (i, j, k) sits in the world."""
    occupied: np.ndarray
    """(nx, ny, nz) bool: voxel intersects some mesh (or its filled interior)."""
    terrain: np.ndarray | None = None
    """(nx, ny, nz) uint8 index into the scene's terrain names, NO_TERRAIN where none; or None."""

    def __post_init__(self) -> None:
        if self.occupied.shape != self.spec.shape or self.occupied.dtype != np.bool_:
            raise SceneError(
                f"occupied must be a bool array of shape {self.spec.shape}, got "
                f"{self.occupied.dtype} {self.occupied.shape}"
            )
        if self.terrain is not None and (
            self.terrain.shape != self.spec.shape or self.terrain.dtype != np.uint8
        ):
            raise SceneError(
                f"terrain must be a uint8 array of shape {self.spec.shape}, got "
                f"{self.terrain.dtype} {self.terrain.shape}"
            )


@numba.njit(cache=True, nogil=True, inline="always")
def _separated(p0: float, p1: float, p2: float, rad: float) -> bool:
    lo = min(p0, min(p1, p2))
    hi = max(p0, max(p1, p2))
    return lo > rad or hi < -rad


@numba.njit(cache=True, nogil=True)
def _tri_box_overlap(tri: np.ndarray, cx: float, cy: float, cz: float, hs: float) -> bool:
    """Akenine-Möller SAT: does triangle `tri` (3, 3) meet the closed cube centred at c?"""
    # Scalars, not a (3, 3) scratch array: an allocation per voxel test was most of the
    # kernel's time on large triangles (floor slabs, walls).
    ax, ay, az = tri[0, 0] - cx, tri[0, 1] - cy, tri[0, 2] - cz
    bx, by, bz = tri[1, 0] - cx, tri[1, 1] - cy, tri[1, 2] - cz
    qx, qy, qz = tri[2, 0] - cx, tri[2, 1] - cy, tri[2, 2] - cz
    # The three box face normals (bounding-box test).
    if _separated(ax, bx, qx, hs) or _separated(ay, by, qy, hs) or _separated(az, bz, qz, hs):
        return False
    # The nine cross products of box axes and triangle edges.
    for e in range(3):
        if e == 0:
            ex, ey, ez = bx - ax, by - ay, bz - az
        elif e == 1:
            ex, ey, ez = qx - bx, qy - by, qz - bz
        else:
            ex, ey, ez = ax - qx, ay - qy, az - qz
        # x cross edge = (0, -ez, ey)
        rad = hs * (abs(ez) + abs(ey))
        if _separated(-ez * ay + ey * az, -ez * by + ey * bz, -ez * qy + ey * qz, rad):
            return False
        # y cross edge = (ez, 0, -ex)
        rad = hs * (abs(ez) + abs(ex))
        if _separated(ez * ax - ex * az, ez * bx - ex * bz, ez * qx - ex * qz, rad):
            return False
        # z cross edge = (-ey, ex, 0)
        rad = hs * (abs(ey) + abs(ex))
        if _separated(-ey * ax + ex * ay, -ey * bx + ex * by, -ey * qx + ex * qy, rad):
            return False
    # The triangle's plane.
    e0x, e0y, e0z = bx - ax, by - ay, bz - az
    e1x, e1y, e1z = qx - bx, qy - by, qz - bz
    nx = e0y * e1z - e0z * e1y
    ny = e0z * e1x - e0x * e1z
    nz = e0x * e1y - e0y * e1x
    d = nx * ax + ny * ay + nz * az
    return abs(d) <= hs * (abs(nx) + abs(ny) + abs(nz))


@numba.njit(cache=True, nogil=True)
def _voxelize_kernel(tris: np.ndarray, out: np.ndarray, hs: float) -> None:
    """Mark in `out` every voxel (unit cubes [i, i+1]^3) that a triangle of `tris` meets.

    `tris` is (T, 3, 3) in voxel units relative to out's voxel (0, 0, 0). Voxels are visited per
    column along the axis the triangle's normal points most along, and only over the span of
    that column its plane crosses; the exact SAT test then decides each voxel.
    """
    # int64 and bool, not literals: the same build as the labelled call in voxelize_mesh
    _voxelize_labelled(tris, out, np.zeros((1, 1, 1), np.uint8), np.int64(0), np.bool_(False), hs)  # type: ignore[arg-type]


@numba.njit(cache=True, nogil=True)
def _voxelize_labelled(
    tris: np.ndarray, out: np.ndarray, label: np.ndarray, tid: int, labelled: bool, hs: float
) -> None:
    """`_voxelize_kernel`, writing `tid` into `label` (same shape as out) for every voxel the
    triangles meet when `labelled`: a voxel already occupied with another label is tested
    again, so later meshes overwrite earlier ones' terrain as a separate pass would."""
    shape = out.shape
    lo = np.empty(3, np.int64)
    hi = np.empty(3, np.int64)
    for t in range(tris.shape[0]):
        tri = tris[t]
        empty = False
        for a in range(3):
            mn = min(tri[0, a], min(tri[1, a], tri[2, a]))
            mx = max(tri[0, a], max(tri[1, a], tri[2, a]))
            lo[a] = max(int(np.ceil(mn - (hs - 0.5))) - 1, 0)
            hi[a] = min(int(np.floor(mx + (hs - 0.5))), shape[a] - 1)
            if lo[a] > hi[a]:
                empty = True
        if empty:
            continue
        e0x = tri[1, 0] - tri[0, 0]
        e0y = tri[1, 1] - tri[0, 1]
        e0z = tri[1, 2] - tri[0, 2]
        e1x = tri[2, 0] - tri[0, 0]
        e1y = tri[2, 1] - tri[0, 1]
        e1z = tri[2, 2] - tri[0, 2]
        n = np.array([e0y * e1z - e0z * e1y, e0z * e1x - e0x * e1z, e0x * e1y - e0y * e1x])
        w = 0
        if abs(n[1]) > abs(n[w]):
            w = 1
        if abs(n[2]) > abs(n[w]):
            w = 2
        u = (w + 1) % 3
        s = (w + 2) % 3
        nn = abs(n[0]) + abs(n[1]) + abs(n[2])
        planar = nn > 0.0 and abs(n[w]) > 1e-12 * nn
        d = n[0] * tri[0, 0] + n[1] * tri[0, 1] + n[2] * tri[0, 2]
        tmin_w = min(tri[0, w], min(tri[1, w], tri[2, w]))
        tmax_w = max(tri[0, w], max(tri[1, w], tri[2, w]))
        idx = np.empty(3, np.int64)
        for iu in range(lo[u], hi[u] + 1):
            for isv in range(lo[s], hi[s] + 1):
                k0 = lo[w]
                k1 = hi[w]
                if planar:
                    # Plane height over the column's (grown) footprint corners.
                    wlo = np.inf
                    whi = -np.inf
                    for cu in (iu + 0.5 - hs, iu + 0.5 + hs):
                        for cs in (isv + 0.5 - hs, isv + 0.5 + hs):
                            z = (d - n[u] * cu - n[s] * cs) / n[w]
                            wlo = min(wlo, z)
                            whi = max(whi, z)
                    # No early exit when wlo > whi: for a triangle lying in a plane of
                    # constant w they differ by rounding only; the margin below absorbs it.
                    wlo = max(wlo, tmin_w)
                    whi = min(whi, tmax_w)
                    k0 = max(k0, int(np.ceil(wlo - (hs - 0.5))) - 1)
                    k1 = min(k1, int(np.floor(whi + (hs - 0.5))))
                idx[u] = iu
                idx[s] = isv
                for kw in range(k0, k1 + 1):
                    idx[w] = kw
                    if out[idx[0], idx[1], idx[2]] and (
                        not labelled or label[idx[0], idx[1], idx[2]] == tid
                    ):
                        continue
                    if _tri_box_overlap(tri, idx[0] + 0.5, idx[1] + 0.5, idx[2] + 0.5, hs):
                        out[idx[0], idx[1], idx[2]] = True
                        if labelled:
                            label[idx[0], idx[1], idx[2]] = tid


@numba.njit(cache=True, nogil=True)
def _triangle_work(tris: np.ndarray) -> np.ndarray:
    """About the voxel tests each triangle (voxel units) costs: the columns its box spans
    across its two widest axes (one or two tests each), plus its own set-up."""
    work = np.empty(tris.shape[0])
    for t in range(tris.shape[0]):
        e = np.empty(3)
        for a in range(3):
            lo = min(tris[t, 0, a], min(tris[t, 1, a], tris[t, 2, a]))
            hi = max(tris[t, 0, a], max(tris[t, 1, a], tris[t, 2, a]))
            e[a] = hi - lo + 1.0
        work[t] = 4.0 * e[0] * e[1] * e[2] / min(e[0], min(e[1], e[2])) + 32.0
    return work


def _mesh_triangles(mesh: trimesh.Trimesh) -> np.ndarray:
    if not isinstance(mesh, trimesh.Trimesh):
        raise SceneError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
    tris = np.asarray(mesh.triangles, dtype=np.float64).reshape(-1, 3, 3)
    if not np.all(np.isfinite(tris)):
        raise SceneError("mesh has non-finite vertex coordinates")
    return tris


def voxelize_into(
    occupied: np.ndarray,
    spec: GridSpec,
    mesh: trimesh.Trimesh,
    *,
    fill: bool = False,
    terrain: np.ndarray | None = None,
    terrain_id: int = NO_TERRAIN,
) -> Region | None:
    """OR one mesh's voxels into `occupied` (in place); the parts outside the grid are dropped.

    With `fill`, the interior of the (closed) mesh is filled too, computed from this mesh's
    voxels alone so other meshes don't close its holes. With `terrain`, the mesh's voxels get
    `terrain_id` there (later meshes overwrite earlier ones). Returns the index region the mesh
    touched, or None when it lies outside the grid.
    """
    if occupied.shape != spec.shape or occupied.dtype != np.bool_:
        raise SceneError(f"occupied must be a bool array of shape {spec.shape}")
    if terrain is not None and (terrain.shape != spec.shape or terrain.dtype != np.uint8):
        raise SceneError(f"terrain must be a uint8 array of shape {spec.shape}")
    if not 0 <= int(terrain_id) <= NO_TERRAIN:
        raise SceneError(f"terrain_id must be in 0..255, got {terrain_id}")
    if not isinstance(mesh, trimesh.Trimesh):
        raise SceneError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    if len(faces) == 0:
        return None
    vertices = np.asarray(mesh.vertices, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(vertices).all():
        raise SceneError("mesh has non-finite vertex coordinates")
    # Corners in voxel units, gathered from the (3x fewer) shared vertices.
    g = ((vertices - spec.origin_array) / spec.voxel_size)[faces]
    used = g.reshape(-1, 3)
    # Per column: numpy's axis-0 reduction of an (N, 3) array is ~5x slower.
    gmin = np.array([used[:, a].min() for a in range(3)])
    gmax = np.array([used[:, a].max() for a in range(3)])
    lo = np.maximum(np.ceil(gmin - (_HALF - 0.5)).astype(np.int64) - 1, 0)
    hi = np.minimum(np.floor(gmax + (_HALF - 0.5)).astype(np.int64), np.asarray(spec.shape) - 1)
    if np.any(lo > hi):
        return None
    region: Region = tuple(slice(int(a), int(b) + 1) for a, b in zip(lo, hi, strict=True))
    if not fill and occupied.flags.c_contiguous and (terrain is None or terrain.flags.c_contiguous):
        # Straight into the grid: no block of the mesh's bounding box to allocate and merge,
        # which cost more than the triangles for a floor slab or a building's walls.
        label = np.zeros((1, 1, 1), np.uint8) if terrain is None else terrain
        labelled = terrain is not None
        # Triangles split over threads by the voxels their boxes span: they write only True
        # and this mesh's id, so two threads meeting on a voxel agree, and a stale read costs
        # one repeated SAT test.
        in_threads(
            [
                lambda a=a, b=b: _voxelize_labelled(
                    g[a:b], occupied, label, int(terrain_id), labelled, _HALF
                )
                for a, b in weighted_chunks(_triangle_work(g))
            ]
        )
        return region
    local = np.zeros(tuple(int(v) for v in hi - lo + 1), dtype=np.bool_)
    _voxelize_kernel(np.ascontiguousarray(g - lo), local, _HALF)
    if fill:
        local = ndimage.binary_fill_holes(local)
    occupied[region] |= local
    if terrain is not None:
        terrain[region][local] = terrain_id
    return region


def voxelize(
    mesh: trimesh.Trimesh,
    voxel_size: float,
    *,
    spec: GridSpec | None = None,
    fill: bool = False,
) -> VoxelGrid:
    """Conservatively voxelize one mesh: every voxel the surface passes through or touches.

    `spec=None` makes the grid aligned to multiples of `voxel_size` that covers the mesh (with
    one voxel of padding); pass a spec to voxelize onto an existing grid (its voxel size wins).
    """
    tris = _mesh_triangles(mesh)
    if spec is None:
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise SceneError(f"voxel_size must be a positive number, got {voxel_size}")
        if len(tris) == 0:
            raise SceneError("cannot size a grid for a mesh with no triangles; pass spec")
        flat = tris.reshape(-1, 3)
        spec = GridSpec.covering(flat.min(axis=0), flat.max(axis=0), voxel_size)
    occupied = np.zeros(spec.shape, dtype=np.bool_)
    voxelize_into(occupied, spec, mesh, fill=fill)
    return VoxelGrid(spec, occupied)


def voxelize_meshes(
    meshes: Sequence[trimesh.Trimesh],
    voxel_size: float,
    *,
    terrains: Sequence[int] | None = None,
    fill: bool | Sequence[bool] = False,
    spec: GridSpec | None = None,
) -> VoxelGrid:
    """Voxelize a scene of several meshes into one grid, keeping each voxel's terrain id.

    `terrains[m]` is mesh m's index into the scene's terrain names (NO_TERRAIN for none); a voxel
    shared by several meshes keeps the last one's. `fill` is one flag or one per mesh.
    """
    meshes = list(meshes)
    fills = [bool(fill)] * len(meshes) if isinstance(fill, bool) else [bool(f) for f in fill]
    ids = [NO_TERRAIN] * len(meshes) if terrains is None else [int(t) for t in terrains]
    if len(fills) != len(meshes) or len(ids) != len(meshes):
        raise SceneError(
            f"got {len(meshes)} meshes but {len(ids)} terrain ids and {len(fills)} fill flags"
        )
    if spec is None:
        if not (np.isfinite(voxel_size) and voxel_size > 0):
            raise SceneError(f"voxel_size must be a positive number, got {voxel_size}")
        points = [_mesh_triangles(m).reshape(-1, 3) for m in meshes]
        points = np.concatenate(points) if points else np.empty((0, 3))
        if len(points) == 0:
            raise SceneError("cannot size a grid for a scene with no triangles; pass spec")
        spec = GridSpec.covering(points.min(axis=0), points.max(axis=0), voxel_size)
    occupied = np.zeros(spec.shape, dtype=np.bool_)
    terrain = np.full(spec.shape, NO_TERRAIN, dtype=np.uint8)
    for mesh, f, tid in zip(meshes, fills, ids, strict=True):
        voxelize_into(occupied, spec, mesh, fill=f, terrain=terrain, terrain_id=tid)
    return VoxelGrid(spec, occupied, terrain)
