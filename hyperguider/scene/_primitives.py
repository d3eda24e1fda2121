"""Parametric scene geometry: boxes, stairs, ramps, rubble fields and a ground slab with gaps.

Each builder takes plain numbers (metres, radians) and returns closed (watertight) trimesh solids
in the world frame, z up. They raise ValueError for combinations the schema cannot check alone
(min_size > max_size, a gap off the ground); the loader turns that into a SceneError with the key.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely.geometry
import shapely.ops
import trimesh

Vec = Sequence[float]

_MAX_TRIES = 1000
"""Consecutive rejected draws after which a rubble field is declared too crowded."""


def _yaw_transform(position: Vec, yaw: float) -> np.ndarray:
    """4x4 transform: rotate by yaw about z, then translate to position."""
    t = trimesh.transformations.rotation_matrix(yaw, [0.0, 0.0, 1.0])
    t[:3, 3] = position
    return t


def box_mesh(center: Vec, size: Vec, yaw: float = 0.0) -> trimesh.Trimesh:
    """A box of edge lengths `size` centred at `center`, turned by `yaw` about z."""
    return trimesh.creation.box(
        extents=np.asarray(size, float), transform=_yaw_transform(center, yaw)
    )


def _profile_transform(origin: Vec, yaw: float) -> np.ndarray:
    """Maps a side profile drawn in (u, z) and extruded across the width to the world: local x =
    the heading u, local y = world z, local z = u x z (the right-hand side), origin at `origin`."""
    u = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    t = np.eye(4)
    t[:3, 0], t[:3, 1], t[:3, 2] = u, up, np.cross(u, up)
    t[:3, 3] = origin
    return t


def stairs_mesh(
    origin: Vec,
    yaw: float,
    steps: int,
    rise: float,
    tread: float,
    width: float,
    landing: float = 0.0,
) -> trimesh.Trimesh:
    """A solid staircase standing on origin's z, ascending along heading `yaw`.

    `origin` is the centre of the first step's front-bottom edge. Step i (0-based) has its top at
    (i + 1) * rise over [i * tread, (i + 1) * tread] along the heading; the last step's top runs on
    for `landing` more metres, so the top surface is at steps * rise and the run is
    steps * tread + landing."""
    profile = [(0.0, 0.0)]
    for i in range(steps):
        profile += [(i * tread, (i + 1) * rise), ((i + 1) * tread, (i + 1) * rise)]
    end = steps * tread + landing
    profile[-1] = (end, steps * rise)
    profile.append((end, 0.0))
    polygon = shapely.geometry.Polygon(profile)
    return trimesh.creation.extrude_polygon(
        polygon, width, transform=_profile_transform(origin, yaw), mid_plane=True
    )


def ramp_mesh(
    start: Vec,
    length: float,
    width: float,
    height: float,
    yaw: float = 0.0,
    thickness: float | None = None,
) -> trimesh.Trimesh:
    """An inclined plane rising `height` over the horizontal run `length` along heading `yaw`.

    `start` is the centre of the low edge. Without `thickness` the ramp is a solid wedge down to
    start's z; with it, a slab whose underside runs `thickness` (measured vertically) below the
    top surface and is cut at start's z, leaving free space under the high end."""
    if thickness is None or thickness >= height:
        profile = [(0.0, 0.0), (length, height), (length, 0.0)]
    else:
        profile = [(0.0, 0.0), (length, height), (length, height - thickness)]
        profile.append((length * thickness / height, 0.0))
    pts = np.array(profile)
    half = width / 2.0
    local = np.concatenate(
        [
            np.column_stack([pts[:, 0], np.full(len(pts), -half), pts[:, 1]]),
            np.column_stack([pts[:, 0], np.full(len(pts), half), pts[:, 1]]),
        ]
    )
    hull = trimesh.Trimesh(vertices=local).convex_hull
    hull.apply_transform(_yaw_transform(start, yaw))
    return hull


def rubble_mesh(
    center: Vec,
    extent: Vec,
    count: int,
    min_size: Vec,
    max_size: Vec,
    seed: int = 0,
) -> trimesh.Trimesh:
    """`count` upright blocks of random size and heading resting on center's z, their centres
    spread uniformly over the `extent` (x, y) rectangle, none overlapping another.

    Deterministic for a seed (numpy Generator). Blocks are drawn one at a time (size, heading,
    position) and redrawn while their bounding circle meets an earlier block's; ValueError if a
    block still does not fit after `_MAX_TRIES` draws in a row."""
    lo, hi = np.asarray(min_size, float), np.asarray(max_size, float)
    if np.any(lo > hi):
        raise ValueError("min_size must not exceed max_size")
    rng = np.random.default_rng(seed)
    cx, cy, cz = (float(v) for v in center)
    ex, ey = (float(v) for v in extent)
    placed = np.empty((count, 3))  # x, y, bounding-circle radius of the blocks so far
    blocks = []
    tries = 0
    while len(blocks) < count:
        size = rng.uniform(lo, hi)
        yaw = rng.uniform(0.0, 2.0 * math.pi)
        x = cx + (rng.uniform() - 0.5) * ex
        y = cy + (rng.uniform() - 0.5) * ey
        r = 0.5 * math.hypot(size[0], size[1])
        n = len(blocks)
        d = np.hypot(placed[:n, 0] - x, placed[:n, 1] - y)
        if np.any(d < placed[:n, 2] + r):
            tries += 1
            if tries >= _MAX_TRIES:
                raise ValueError(
                    f"only {n} of {count} non-overlapping blocks fit in the extent; "
                    "lower count or max_size, or enlarge extent"
                )
            continue
        tries = 0
        placed[n] = (x, y, r)
        blocks.append(box_mesh((x, y, cz + size[2] / 2.0), size, yaw))
    return trimesh.util.concatenate(blocks)


def ground_meshes(
    lower: Vec,
    upper: Vec,
    thickness: float,
    gaps: Sequence[tuple[Vec, Vec, float | None]] = (),
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh | None]]:
    """The ground slab (top at z = 0 over the [lower, upper] xy rectangle) with gaps cut out.

    Each gap is (min_xy, max_xy, depth): the ground is removed over the rectangle, and when depth
    is given a floor slab of the same thickness is put with its top at -depth (a step-down or a
    pit), else nothing (a hole). The ground is made deep enough that its sides wall every floor.
    Returns the ground and one floor (or None) per gap. ValueError if a gap misses the ground or
    the gaps remove all of it."""
    ground = shapely.geometry.box(lower[0], lower[1], upper[0], upper[1])
    cuts = []
    for i, (g_lo, g_hi, _) in enumerate(gaps):
        cut = shapely.geometry.box(g_lo[0], g_lo[1], g_hi[0], g_hi[1])
        if not cut.intersection(ground).area > 0:
            raise ValueError(f"gap {i} does not overlap the ground")
        cuts.append(cut)
    if cuts:
        ground = ground.difference(shapely.ops.unary_union(cuts))
    if ground.is_empty or ground.area <= 0:
        raise ValueError("the gaps remove all of the ground")
    depths = [d for _, _, d in gaps if d is not None]
    total = thickness + (max(depths) if depths else 0.0)
    polygons = list(ground.geoms) if hasattr(ground, "geoms") else [ground]
    shift = trimesh.transformations.translation_matrix([0.0, 0.0, -total])
    parts = [
        trimesh.creation.extrude_polygon(p, total, transform=shift)
        for p in polygons
        if isinstance(p, shapely.geometry.Polygon) and p.area > 0
    ]
    slab = trimesh.util.concatenate(parts)
    floors: list[trimesh.Trimesh | None] = []
    for g_lo, g_hi, depth in gaps:
        if depth is None:
            floors.append(None)
            continue
        c = ((g_lo[0] + g_hi[0]) / 2, (g_lo[1] + g_hi[1]) / 2, -depth - thickness / 2)
        floors.append(box_mesh(c, (g_hi[0] - g_lo[0], g_hi[1] - g_lo[1], thickness)))
    return slab, floors
