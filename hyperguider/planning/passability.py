"""How passable a path is, measured on the voxel map in the terms of the standable rule: the
free width across the path at the trunk's height band, the headroom over the supporting
surface and the step from the previous cell, against what the robot needs there.

`narrowest_passages` names the k tightest places along a global path; `separation`
explains why no path joins two cells (`planning.separation`). The needs are the rule's own
(`mapping.standable`), rounded to whole voxels as the map rounds them, so that a measured
width below the need is exactly a place the map closes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mapping.grid import GridSpec
from ..mapping.obstacles import box_voxels
from ..mapping.standable import Standability, _reach

_EPS = 1e-9
REACH = 3.0
"""Metres a width ray looks sideways; a chord this long or longer counts as open."""
CHUNK = 128
"""Path cells whose rays are sampled at once (~35 MB of samples at 5 cm)."""
TILTS = np.deg2rad(np.linspace(-45.0, 45.0, 9))
"""Ray directions tried around the path's perpendicular: the width is the shortest chord,
so a path crossing a door at an angle still measures the door, not its diagonal."""


@dataclass(frozen=True)
class BodyNeeds:
    """What the standable rule asks of the free space around the trunk (m), for one robot on
    one voxel size."""

    name: str
    """The robot's name, for messages."""
    width: float
    """Free width the map needs across the path: the body disk (the robot's standing width)
    rounded up to an odd number of whole voxels, as `standable_cells` tests it."""
    body_width: float
    """The robot's standing width itself (2 x the body disk radius)."""
    turn: float
    """Diameter of the circle the body sweeps turning on the spot (its length and width). The
    global map does not test it (its body disk is isotropic); reported so an operator sees
    where only a straight pass fits."""
    headroom: float
    """Free height above the supporting surface the trunk needs: the lowest trunk height of
    the band plus the clearance above it, in whole voxels."""
    step: float
    """Highest step within the body disk the feet may step onto, in whole voxels (the rule's
    `rise`); anything higher within the disk closes the cell."""

    def text(self) -> str:
        """'go1 needs 0.35 m of width (its body is 0.29 m wide), ...'."""
        return (
            f"{self.name} needs {self.width:.2f} m of width (its body is "
            f"{self.body_width:.2f} m wide, rounded up to whole voxels), {self.turn:.2f} m to "
            f"turn on the spot, {self.headroom:.2f} m of headroom, and climbs steps up to "
            f"{self.step:.2f} m"
        )


def body_needs(params: Standability, spec: GridSpec, name: str, length: float = 0.0) -> BodyNeeds:
    """The needs of the rule `params` on `spec`'s voxels; `length`: the body's length (m)."""
    h = spec.voxel_size
    _, above_n, radius = _reach(spec, params)
    head_n = int(math.ceil(0.5 + params.h_min / h - _EPS)) + above_n
    rise_n = _rise_cells(params, h)
    body = 2.0 * params.body_radius
    return BodyNeeds(
        name=name,
        width=(2 * radius + 1) * h if params.body_radius > 0 else 0.0,
        body_width=body,
        turn=float(math.hypot(max(length, body), body)),
        headroom=head_n * h,
        step=(rise_n if params.rise is not None else 10**6) * h,
    )


def robot_needs(robot, params: Standability, spec: GridSpec) -> BodyNeeds:
    """`body_needs` for a loaded Quadruped: its length is the longer of the trunk and the
    stance's foot span."""
    feet = np.asarray(robot.nominal_feet_in_trunk)[:, 0]
    length = max(2.0 * float(robot.trunk_half_extents[0]), float(feet.max() - feet.min()))
    return body_needs(params, spec, robot.name, length)


def _rise_cells(params: Standability, h: float) -> int:
    if params.rise is None:
        return 0
    return max(int(math.ceil((params.rise - h / 2) / h - _EPS)), 0)


@dataclass(frozen=True)
class Profile:
    """Measurements at each cell of a path (m); inf where nothing limits within reach."""

    cells: np.ndarray
    """(N, 3) the path's cells."""
    points: np.ndarray
    """(N, 3) their centres in world coordinates."""
    width: np.ndarray
    """(N,) shortest free chord through the cell at its trunk band, within ±45° of the
    perpendicular to the path (inf: open for REACH m)."""
    headroom: np.ndarray
    """(N,) free height from the supporting surface to the next occupied voxel above the trunk
    (inf: none in the map; nan: no support)."""
    step: np.ndarray
    """(N,) height difference of the supporting surface to the neighbouring cells' (m)."""
    support_z: np.ndarray
    """(N,) height of the supporting surface (top face of the voxel under the trunk)."""


def _support(occ: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(highest occupied index at or below each cell, lowest occupied index above it); -1 /
    nz where there is none."""
    nz = occ.shape[2]
    cols = occ[cells[:, 0], cells[:, 1], :]  # (N, nz)
    k = np.arange(nz)
    kc = cells[:, 2][:, None]
    below = np.where(cols & (k <= kc), k, -1).max(axis=1)
    above = np.where(cols & (k > kc), k, nz).min(axis=1)
    return below, above


def _directions(cells: np.ndarray) -> np.ndarray:
    """(N, 2) unit horizontal direction of the path at each cell, from its cells two ahead and
    two behind (x for a path with no horizontal extent)."""
    xy = cells[:, :2].astype(float)
    n = len(xy)
    ahead = xy[np.minimum(np.arange(n) + 2, n - 1)]
    behind = xy[np.maximum(np.arange(n) - 2, 0)]
    d = ahead - behind
    norm = np.linalg.norm(d, axis=1)
    d = np.where(norm[:, None] > 0, d / np.maximum(norm, _EPS)[:, None], [1.0, 0.0])
    return d


def _chords(
    blocked: np.ndarray, origin: np.ndarray, h: float, centres: np.ndarray, perp: np.ndarray
) -> np.ndarray:
    """(n,) shortest chord through each centre (xy, m) along the directions TILTS around
    `perp`: the free run to the first blocked column (or the edge of `blocked`, whose cell
    (0, 0) has its corner at `origin`) on both sides."""
    step = h / 4
    t = (np.arange(1, int(REACH / step) + 1) * step).astype(np.float32)  # (S,)
    ang = np.arctan2(perp[:, 1], perp[:, 0])[:, None] + TILTS[None, :]  # (n, D)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1).astype(np.float32)  # (n, D, 2)
    rel = ((centres - origin) / h).astype(np.float32)
    side = []
    for sign in (1.0, -1.0):
        p = rel[:, None, None, :] + (sign / h) * u[:, :, None, :] * t[None, None, :, None]
        idx = np.floor(p).astype(np.int32)  # (n, D, S, 2)
        inside = (
            (idx >= 0).all(-1) & (idx[..., 0] < blocked.shape[0]) & (idx[..., 1] < blocked.shape[1])
        )
        ii = np.clip(idx[..., 0], 0, blocked.shape[0] - 1)
        jj = np.clip(idx[..., 1], 0, blocked.shape[1] - 1)
        hit = ~inside | blocked[ii, jj]
        first = np.argmax(hit, axis=-1)  # (n, D)
        # The boundary lies between the last free sample and the first blocked one.
        side.append(np.where(hit.any(-1), t[first] - step / 2, np.inf))
    best = (side[0] + side[1]).min(axis=1).astype(float)
    best[best >= REACH] = np.inf
    return best


def _widths(
    occupied: np.ndarray, spec: GridSpec, cells: np.ndarray, bands: np.ndarray, perp: np.ndarray
) -> np.ndarray:
    """`_chords` for cells grouped by their band of layers, each group on the columns within
    REACH of its cells only (a staircase's bands are local; the rays never reach further)."""
    h = spec.voxel_size
    pad = int(math.ceil(REACH / h)) + 1
    points = spec.index_to_world(cells)[:, :2]
    width = np.full(len(cells), np.inf)
    for band in np.unique(bands, axis=0):
        sel = np.flatnonzero((bands == band).all(axis=1))
        lo = np.maximum(cells[sel, :2].min(axis=0) - pad, 0)
        hi = np.minimum(cells[sel, :2].max(axis=0) + pad + 1, occupied.shape[:2])
        block = occupied[lo[0] : hi[0], lo[1] : hi[1], band[0] : band[1] + 1].any(axis=2)
        origin = np.asarray(spec.origin[:2]) + lo * h
        for part in np.array_split(sel, max(1, len(sel) // CHUNK)):
            width[part] = _chords(block, origin, h, points[part], perp[part])
    return width


def profile(
    occupied: np.ndarray, spec: GridSpec, params: Standability, cells: np.ndarray
) -> Profile:
    """Measure width, headroom and step at every cell of a path on `occupied`.

    The width is measured in the layers the rule keeps free within the body disk: from
    `rise` above the support to `clearance` above the trunk; columns outside the map count as
    blocked (there is nothing to stand on there)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    h = spec.voxel_size
    nz = occupied.shape[2]
    _, above_n, _ = _reach(spec, params)
    rise_n = _rise_cells(params, h) if params.rise is not None else 0
    below, above = _support(occupied, cells)
    supported = below >= 0
    top = spec.origin[2] + (below + 1) * h
    support_z = np.where(supported, top, np.nan)
    headroom = np.where(above < nz, (above - below - 1) * h, np.inf)
    headroom = np.where(supported, headroom, np.nan)
    dz = np.abs(np.diff(support_z))
    dz = np.where(np.isnan(dz), 0.0, dz)
    step = np.zeros(len(cells))
    if len(cells) > 1:
        step[1:] = dz
        step[:-1] = np.maximum(step[:-1], dz)
    k = cells[:, 2]
    lo = np.where(supported & (params.rise is not None), np.minimum(below + 1 + rise_n, k), k)
    # Up to the trunk's own ceiling: an obstacle over the trunk is headroom, not width.
    hi = np.minimum(np.minimum(k + above_n, above - 1), nz - 1)
    lo = np.minimum(lo, hi)
    d = _directions(cells)
    perp = np.stack([-d[:, 1], d[:, 0]], axis=1)
    width = _widths(occupied, spec, cells, np.stack([lo, hi], axis=1), perp)
    return Profile(cells, spec.index_to_world(cells), width, headroom, step, support_z)


@dataclass(frozen=True)
class Passage:
    """One tight place along a path."""

    index: int
    """Index of its cell in the path."""
    position: np.ndarray
    """(3,) world position of the trunk cell there (m)."""
    width: float
    headroom: float
    step: float

    def text(self, needs: BodyNeeds) -> str:
        """'(x, y, z) m: 0.40 m wide (go1 needs 0.35 m), headroom 0.80 m, step 0.00 m'."""
        x, y, z = self.position
        wide = "open" if not math.isfinite(self.width) else f"{self.width:.2f} m wide"
        turn = ", too narrow to turn on the spot" if self.width < needs.turn else ""
        head = "no ceiling" if not math.isfinite(self.headroom) else f"{self.headroom:.2f} m"
        return (
            f"({x:.2f}, {y:.2f}, {z:.2f}) m: {wide} ({needs.name} needs {needs.width:.2f} m"
            f"{turn}), headroom {head}, step {self.step:.2f} m"
        )


def narrowest_passages(
    occupied: np.ndarray,
    spec: GridSpec,
    params: Standability,
    cells: np.ndarray,
    k: int = 3,
    spacing: float = 0.5,
) -> list[Passage]:
    """The `k` narrowest places along a path, narrowest first, at least `spacing` m of path
    apart (one door is one place, not the run of cells through it); places open for REACH m
    are left out."""
    prof = profile(occupied, spec, params, cells)
    if len(prof.cells) == 0:
        return []
    seg = np.linalg.norm(np.diff(prof.points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    order = np.lexsort((np.arange(len(arc)), prof.width))  # narrowest, then earliest
    taken: list[int] = []
    for i in order:
        if len(taken) >= k or not math.isfinite(prof.width[i]):
            break
        if all(abs(arc[i] - arc[j]) >= spacing for j in taken):
            taken.append(int(i))
    return [
        Passage(i, prof.points[i], float(prof.width[i]), float(prof.headroom[i]),
                float(prof.step[i]))
        for i in taken
    ]  # fmt: skip


def passages_with_boxes(
    base: np.ndarray,
    spec: GridSpec,
    params: Standability,
    boxes,
    cells: np.ndarray,
    k: int = 3,
) -> list[Passage]:
    """`narrowest_passages` on the scene voxels `base` plus obstacle `boxes` (BoxObstacle),
    built for the path's surroundings only (its bounding box and REACH around it): a front
    end measures a published path without reading the occupancy a planner thread edits."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    if len(cells) == 0:
        return []
    pad = int(math.ceil(REACH / spec.voxel_size)) + 1
    lo = np.maximum(cells[:, :2].min(axis=0) - pad, 0)
    hi = np.minimum(cells[:, :2].max(axis=0) + pad + 1, base.shape[:2])
    origin = spec.origin_array + np.array([lo[0], lo[1], 0]) * spec.voxel_size
    sub = GridSpec(tuple(origin), spec.voxel_size, (*(hi - lo), base.shape[2]))
    occ = np.array(base[lo[0] : hi[0], lo[1] : hi[1], :])
    for box in boxes:
        put = box_voxels(box, sub)
        if put is not None:
            occ[put[0]] |= put[1]
    shift = np.array([lo[0], lo[1], 0])
    # Positions come out in world metres either way; indices are the path's own.
    return narrowest_passages(occ, sub, params, cells - shift, k)


__all__ = [
    "BodyNeeds",
    "Passage",
    "Profile",
    "body_needs",
    "narrowest_passages",
    "passages_with_boxes",
    "profile",
    "robot_needs",
]
