"""The scene as MuJoCo geoms. MuJoCo collides a mesh geom as its convex hull, so only a convex
scene mesh may go in as a mesh (a box as a box); a non-convex one (a staircase, a room, a
scan) is split into boxes: vertical rays on a grid find each column's solid spans (exact in
height, the grid's pitch across), and columns with the same spans merge into larger boxes."""

from __future__ import annotations

import math
from xml.etree import ElementTree as ET

import numpy as np
import trimesh

MAX_COLUMNS = 40_000
"""Rays cast per non-convex mesh at most: a larger mesh gets a coarser grid."""
SURFACE_THICKNESS = 0.02
"""An open (non-watertight) surface becomes a slab this thick under each hit (m)."""
_ROUND = 1e-4
"""Spans equal to this (m) merge into one box."""


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.asarray(values, dtype=float).reshape(-1))


def _box(name: str, center, half, rotation: np.ndarray | None = None) -> ET.Element:
    attrs = {"name": name, "type": "box", "pos": _fmt(center), "size": _fmt(half)}
    if rotation is not None:
        attrs["xyaxes"] = _fmt(np.asarray(rotation)[:, :2].T)
    return ET.Element("geom", attrs)


def _as_box(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray] | None:
    """(4x4 transform, extents) when the mesh is a box, else None."""
    if len(mesh.vertices) != 8 or not mesh.is_volume:
        return None
    obb = mesh.bounding_box_oriented
    if not math.isclose(float(obb.volume), float(mesh.volume), rel_tol=1e-6):
        return None
    return np.asarray(obb.primitive.transform), np.asarray(obb.primitive.extents)


def _spans(z: np.ndarray, watertight: bool) -> list[tuple[float, float]]:
    """Solid (bottom, top) spans of one column from its ray hits (any order)."""
    z = np.sort(z)[::-1]
    if len(z):  # a ray through a shared edge hits both triangles: one crossing
        z = z[np.concatenate([[True], np.abs(np.diff(z)) > 1e-7])]
    if watertight and len(z) % 2 == 0:
        return [(float(z[i + 1]), float(z[i])) for i in range(0, len(z), 2)]
    return [(float(v) - SURFACE_THICKNESS, float(v)) for v in z]


def split_mesh(mesh: trimesh.Trimesh, pitch: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, half extents) of the boxes that fill a mesh column by column."""
    lo, hi = mesh.bounds
    size = hi[:2] - lo[:2]
    pitch = max(float(pitch), math.sqrt(float(size[0] * size[1]) / MAX_COLUMNS))
    n = np.maximum(np.ceil(size / pitch).astype(int), 1)
    ix, iy = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
    xy = lo[:2] + (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5) * pitch
    origins = np.column_stack([xy, np.full(len(xy), hi[2] + 1.0)])
    dirs = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
    locs, ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=True)
    watertight = bool(mesh.is_watertight)
    keys: list[tuple] = [()] * len(xy)
    if len(ray):
        order = np.argsort(ray, kind="stable")
        ray, z = ray[order], locs[order, 2]
        cuts = np.flatnonzero(np.diff(ray)) + 1
        for rays, zs in zip(np.split(ray, cuts), np.split(z, cuts), strict=True):
            keys[int(rays[0])] = tuple(
                (round(a / _ROUND) * _ROUND, round(b / _ROUND) * _ROUND)
                for a, b in _spans(zs, watertight)
            )
    grid = np.empty((n[0], n[1]), dtype=object)
    for k, key in enumerate(keys):
        grid[k // n[1], k % n[1]] = key
    # runs along x in each row, then identical runs stacked along y
    open_rects: dict[tuple, int] = {}
    rects: list[list] = []  # [i0, i1, j0, j1, key]
    for j in range(n[1]):
        now: dict[tuple, int] = {}
        i = 0
        while i < n[0]:
            key = grid[i, j]
            i1 = i
            while i1 + 1 < n[0] and grid[i1 + 1, j] == key:
                i1 += 1
            if key:
                seg = (i, i1, key)
                if seg in open_rects:
                    rects[open_rects[seg]][3] = j
                    now[seg] = open_rects[seg]
                else:
                    rects.append([i, i1, j, j, key])
                    now[seg] = len(rects) - 1
            i = i1 + 1
        open_rects = now
    out = []
    for i0, i1, j0, j1, key in rects:
        cx = lo[0] + (i0 + i1 + 1) / 2 * pitch
        cy = lo[1] + (j0 + j1 + 1) / 2 * pitch
        hx, hy = (i1 - i0 + 1) / 2 * pitch, (j1 - j0 + 1) / 2 * pitch
        for bottom, top in key:
            if top - bottom > 1e-6:
                out.append(
                    (np.array([cx, cy, (top + bottom) / 2]), np.array([hx, hy, (top - bottom) / 2]))
                )
    return out


def scene_geoms(
    scene, pitch: float, obstacles=()
) -> tuple[list[ET.Element], list[ET.Element], dict]:
    """(geoms, mesh assets, {mesh name: how it went in}) for the scene's meshes and the
    virtual boxes `obstacles` ((centre, size, yaw) each). Scene geoms collide only with the
    robot (conaffinity of the robot's contype)."""
    from ._robot_mjcf import ROBOT_GROUP

    geoms: list[ET.Element] = []
    assets: list[ET.Element] = []
    how: dict[str, str] = {}
    for m, part in enumerate(scene.meshes):
        mesh = part.mesh
        box = _as_box(mesh)
        if box is not None:
            T, ext = box
            geoms.append(_box(f"scene{m}", T[:3, 3], ext / 2, T[:3, :3]))
            how[part.name] = "box"
        elif mesh.is_volume and mesh.is_convex:
            assets.append(ET.Element("mesh", name=f"scene{m}_mesh", vertex=_fmt(mesh.vertices)))
            geoms.append(ET.Element("geom", name=f"scene{m}", type="mesh", mesh=f"scene{m}_mesh"))
            how[part.name] = "convex mesh"
        else:
            boxes = split_mesh(mesh, pitch)
            for b, (c, h) in enumerate(boxes):
                geoms.append(_box(f"scene{m}_{b}", c, h))
            how[part.name] = f"{len(boxes)} boxes"
    for k, (center, size, yaw) in enumerate(obstacles):
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        geoms.append(_box(f"obstacle{k}", center, np.asarray(size, dtype=float) / 2, rot))
    for g in geoms:
        g.set("contype", "0")
        g.set("conaffinity", str(ROBOT_GROUP))
    return geoms, assets, how
