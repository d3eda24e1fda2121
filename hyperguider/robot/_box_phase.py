"""The broad phase for virtual obstacle boxes (issue 21): only boxes whose bounding box
overlaps a robot shape's go to coal's narrow phase.

Before this, every robot shape was paired with every box in one pinocchio GeometryModel, so a
check cost shapes × boxes narrow phases (go1, 2,000 boxes: 66,000 per state) and every box
edit rebuilt that model. Now the world keeps each box's world AABB next to the box
(`CollisionWorld`); a snapshot of them (`BoxSet`, once per edit version) hashes them into a
plane grid. A check asks the grid for the boxes near a cube around the trunk that holds the
robot in every joint configuration (one placement read and a few dict look-ups: the common
case, no box near, stops there), then for the boxes near the shapes' union AABB, and tests
those against each shape's AABB. The narrow phase is the one pinocchio runs for a pair
(coal's, same request, same placements), so the contacts are exactly those of the all-pairs
check."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from hyperguider.robot._model import Quadruped

CELL = 0.5
"""Metres: the edge of the plane grid the boxes are hashed into by their AABBs."""
WIDE = 64
"""A box covering more grid cells than this is not hashed: every query tests it."""
PAD = 1e-3
"""Metres every shape's AABB is grown by: a box a rounding error away from a shape's AABB
still reaches the narrow phase, which alone decides."""


@dataclass(frozen=True, eq=False)
class BoxSet:
    """An immutable snapshot of the obstacle boxes, in the world's order."""

    ids: tuple[str, ...]
    shapes: tuple[Any, ...]
    """coal.Box per box."""
    poses: tuple[Any, ...]
    """coal.Transform3s per box (world placement)."""
    lo: np.ndarray
    """(N, 3) world AABB minimum corner per box."""
    hi: np.ndarray
    """(N, 3) world AABB maximum corner per box."""
    cells: dict[tuple[int, int], list[int]]
    """Grid cell (ix, iy) -> the boxes whose AABB covers it (`_grid`)."""
    wide: tuple[int, ...]
    """The boxes covering more than WIDE cells (in no cell: every query tests them)."""
    rows: list[list[float]]
    """Per box, its AABB as six floats (min, then max corner): for the exact test."""

    def any_near(self, lo: np.ndarray, hi: np.ndarray) -> bool:
        """Whether a box may overlap the AABB [lo, hi]: one covers a grid cell it covers."""
        if self.wide:
            return True
        x0, x1 = _span(float(lo[0]), float(hi[0]))
        y0, y1 = _span(float(lo[1]), float(hi[1]))
        cells = self.cells
        return any((ix, iy) in cells for ix in range(x0, x1) for iy in range(y0, y1))

    def near(self, lo: np.ndarray, hi: np.ndarray) -> list[int]:
        """Sorted indices of the boxes whose AABB overlaps the AABB [lo, hi]: the grid cells
        it covers give the candidates (a few dict look-ups, not a pass over every box), then
        their AABBs are tested exactly. Plain Python: a query touches a handful of boxes, and
        a numpy call costs more than that."""
        x0, x1 = _span(float(lo[0]), float(hi[0]))
        y0, y1 = _span(float(lo[1]), float(hi[1]))
        cells, found = self.cells, set(self.wide)
        for ix in range(x0, x1):
            for iy in range(y0, y1):
                got = cells.get((ix, iy))
                if got:
                    found.update(got)
        if not found:
            return []
        ax, ay, az = lo.tolist()
        bx, by, bz = hi.tolist()
        rows = self.rows
        out = []
        for k in sorted(found):
            r = rows[k]
            if (
                r[0] <= bx
                and r[1] <= by
                and r[2] <= bz
                and r[3] >= ax
                and r[4] >= ay
                and r[5] >= az
            ):
                out.append(k)
        return out


def _span(lo: float, hi: float) -> tuple[int, int]:
    """The grid cells [first, last + 1) an interval covers."""
    return math.floor(lo / CELL), math.floor(hi / CELL) + 1


def _grid(lo: np.ndarray, hi: np.ndarray) -> tuple[dict[tuple[int, int], list[int]], tuple]:
    """(cell -> boxes, wide boxes) of the boxes' AABBs (`BoxSet`)."""
    cells: dict[tuple[int, int], list[int]] = {}
    wide = []
    for k, (a, b) in enumerate(zip(lo.tolist(), hi.tolist(), strict=True)):
        (x0, x1), (y0, y1) = _span(a[0], b[0]), _span(a[1], b[1])
        if (x1 - x0) * (y1 - y0) > WIDE:
            wide.append(k)
            continue
        for ix in range(x0, x1):
            for iy in range(y0, y1):
                cells.setdefault((ix, iy), []).append(k)
    return cells, tuple(wide)


EMPTY = BoxSet((), (), (), np.empty((0, 3)), np.empty((0, 3)), {}, (), [])


def box_aabb(rotation: np.ndarray, center: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(2, 3) world AABB (min, max) of a box of full edge lengths `size` at `center`."""
    half = np.abs(rotation) @ (np.asarray(size, dtype=float) / 2.0)
    return np.stack([center - half, center + half])


def box_set(items: list[tuple[str, Any, pin.SE3, np.ndarray]]) -> BoxSet:
    """A snapshot of (id, coal shape, placement, (2, 3) AABB) per box."""
    if not items:
        return EMPTY
    aabb = np.array([a for *_, a in items]).reshape(-1, 2, 3)
    lo, hi = aabb[:, 0].copy(), aabb[:, 1].copy()
    return BoxSet(
        tuple(k for k, *_ in items),
        tuple(g for _, g, _, _ in items),
        tuple(coal.Transform3s(m.rotation, m.translation) for _, _, m, _ in items),
        lo,
        hi,
        *_grid(lo, hi),
        np.hstack([lo, hi]).tolist(),
    )


def collision_request(max_contacts: int) -> Any:
    """The request pinocchio's computeCollisions makes for a pair (`_workspace._PairModel`):
    contacts on, no warm-started GJK (repeatable contacts), its distance bound."""
    req = coal.CollisionRequest()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        req.enable_cached_gjk_guess = False
    req.num_max_contacts = max_contacts
    req.enable_contact = True
    req.distance_upper_bound = req.security_margin + 1e-6  # as pinocchio's computeCollision
    return req


class BoxPhase:
    """Per workspace (per thread): the robot's checked shapes against a BoxSet."""

    def __init__(self, robot: Quadruped, max_contacts: int) -> None:
        checked = robot.checked
        objs = checked.model.geometryObjects
        self._joint = np.array([int(go.parentJoint) for go in objs])
        self._placement = [go.placement for go in objs]
        self._geometry = [go.geometry for go in objs]
        centre, half = [], []
        for go in objs:
            go.geometry.computeLocalAABB()
            lo = np.asarray(go.geometry.aabb_local.min_, dtype=float)
            hi = np.asarray(go.geometry.aabb_local.max_, dtype=float)
            R, t = go.placement.rotation, go.placement.translation
            centre.append(R @ ((lo + hi) / 2) + t)  # in the parent joint's frame
            half.append(np.abs(R) @ ((hi - lo) / 2) + PAD)
        self._centre, self._half = np.array(centre), np.array(half)
        self._root = 1  # the free flyer: its placement is the trunk's
        self._reach = _reach(robot.model, self._root)[self._joint] + np.linalg.norm(
            np.abs(self._centre) + self._half, axis=1
        )
        """Per shape, a bound on how far from the trunk frame's origin it reaches, whatever
        the joint angles: the joint offsets along its chain plus its AABB's far corner."""
        self._req = collision_request(max_contacts)
        self._res = coal.CollisionResult()

    def pairs(self, data: pin.Data, shapes: np.ndarray, boxes: BoxSet) -> list[tuple[int, int]]:
        """(shape, box) index pairs whose AABBs overlap, shape-major, boxes in order, at the
        joint placements in `data` (after an FK); `shapes`: the shape indices to check."""
        if not len(boxes.ids) or not len(shapes):
            return []
        oMi = data.oMi
        r = float(self._reach[shapes].max())
        o = oMi[self._root].translation
        if not boxes.any_near(o - r, o + r):
            return []
        joints = np.unique(self._joint[shapes])
        M = np.array([oMi[j].homogeneous for j in joints.tolist()])
        R, t = M[:, :3, :3], M[:, :3, 3]
        slot = np.searchsorted(joints, self._joint[shapes])
        c = np.einsum("sij,sj->si", R[slot], self._centre[shapes]) + t[slot]
        h = np.einsum("sij,sj->si", np.abs(R[slot]), self._half[shapes])
        lo, hi = c - h, c + h
        # The boxes near the shapes' union AABB (where boxes are dense, many fewer than in
        # the cube), then each shape's against them.
        found = boxes.near(lo.min(axis=0), hi.max(axis=0))
        if not found:
            return []
        near = np.array(found)
        over = np.all(boxes.lo[near][None] <= hi[:, None], axis=2) & np.all(
            boxes.hi[near][None] >= lo[:, None], axis=2
        )
        s, k = np.nonzero(over)
        return list(zip(shapes[s].tolist(), near[k].tolist(), strict=True))

    def collide(
        self, data: pin.Data, shape: int, box: int, boxes: BoxSet
    ) -> tuple[Any, ...] | None:
        """coal's narrow phase for one shape and one box: its contacts (coal.Contact, up to
        the request's maximum), None when they do not touch."""
        m = data.oMi[int(self._joint[shape])] * self._placement[shape]  # = pinocchio's oMg
        res = self._res
        res.clear()
        coal.collide(
            self._geometry[shape],
            coal.Transform3s(m.rotation, m.translation),
            boxes.shapes[box],
            boxes.poses[box],
            self._req,
            res,
        )
        if not res.isCollision():
            return None
        return tuple(res.getContact(j) for j in range(res.numContacts()))


def _reach(model: pin.Model, root: int) -> np.ndarray:
    """Per joint, the sum of the joint offsets from `root` down to it (inf off its subtree):
    no joint angle takes it farther than that from the root joint's origin."""
    out = np.full(model.njoints, np.inf)
    out[root] = 0.0
    for j in range(root + 1, model.njoints):  # pinocchio numbers parents before children
        parent = model.parents[j]
        if np.isfinite(out[parent]):
            out[j] = out[parent] + np.linalg.norm(model.jointPlacements[j].translation)
    return out
