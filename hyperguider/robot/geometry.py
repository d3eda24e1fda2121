"""A robot's collision geometry for coal: the URDF's shapes, meshes as convex hulls, and which
part of each foot is the contact element that is allowed to touch the ground.

Which shapes may touch the scene is decided by *where* they are, not by which link they hang
on: ANYmal's foot link carries the lower shank cylinder as well as the foot sphere, and a
shank hitting a stair nosing is a collision whatever link owns it. A leg's contact element is
the set of last-link shapes lying wholly within `CONTACT_ELEMENT_RADIUS` of the foot point; its
contact ball is the element's bounding sphere plus a few millimetres. `robot.sole` says what
the element (and the tip of a shank reaching into the ball) may touch."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from hyperguider.errors import RobotError
from hyperguider.robot._catalog import package_share_dir
from hyperguider.robot.legs import Leg

TINY_SHAPE = 0.01
"""Collision shapes smaller than this (m) are sensor placeholders: dropped."""
CONTACT_ELEMENT_RADIUS = 0.06
"""A last-link shape wholly within this distance (m) of the foot point is the foot's contact
element (a foot sphere, a foot mesh); a longer one (a shank that reaches the sole) is not."""
CONTACT_BALL_MARGIN = 0.005
"""Contacts this close (m) outside the contact element still count as the foot's own."""


@dataclass(frozen=True, eq=False)
class CollisionGeometry:
    """The checked shapes of one robot and what each of them is."""

    model: pin.GeometryModel
    links: tuple[str, ...]
    """Link name per shape."""
    leg: np.ndarray
    """(G,) leg index per shape, -1 for the trunk."""
    contact_element: np.ndarray
    """(G,) bool: the shape is (part of) a foot's contact element."""
    on_last_link: np.ndarray
    """(G,) bool: the shape moves with a leg's last joint (its contacts near the foot are the
    foot's)."""
    foot_balls: np.ndarray
    """(4, 4): per leg the contact ball's centre in the last joint's frame and its radius."""


def collision_geometry(model: pin.Model, path: Path, legs: tuple[Leg, ...]) -> CollisionGeometry:
    """The URDF's collision shapes, meshes replaced by convex hulls, sensor dots dropped, with
    each leg's contact element and contact ball."""
    dirs = [str(package_share_dir())] + [str(p) for p in path.parents][:4]
    try:
        raw = pin.buildGeomFromUrdf(model, str(path), pin.COLLISION, package_dirs=dirs)
    except Exception as exc:
        raise RobotError(f"{path}: cannot load collision geometry: {exc}") from exc
    joint_leg = {j: i for i, leg in enumerate(legs) for j in leg.joint_ids}
    out = pin.GeometryModel()
    links: list[str] = []
    leg_of: list[int] = []
    last: list[bool] = []
    for go in raw.geometryObjects:
        shape = go.geometry
        placement = pin.SE3(go.placement)
        if isinstance(shape, coal.BVHModelBase):
            shape, centre = _convex(shape)
            if centre is not None:
                placement = placement * pin.SE3(np.eye(3), centre)
        c = local_corners(shape)
        if np.max(c.max(axis=0) - c.min(axis=0)) < TINY_SHAPE:
            continue
        leg = joint_leg.get(go.parentJoint, -1)
        obj = pin.GeometryObject(go.name, go.parentJoint, go.parentFrame, placement, shape)
        out.addGeometryObject(obj)
        links.append(model.frames[go.parentFrame].name)
        leg_of.append(leg)
        last.append(leg >= 0 and go.parentJoint == legs[leg].joint_ids[2])
    if not out.ngeoms:
        raise RobotError(f"{path}: the URDF has no collision geometry")
    leg_arr, last_arr = np.array(leg_of), np.array(last, dtype=bool)
    element, balls = _contact_elements(out, leg_arr, last_arr, legs)
    return CollisionGeometry(out, tuple(links), leg_arr, element, last_arr, balls)


def _shape_points(shape: Any, placement: pin.SE3) -> np.ndarray:
    """Points bounding a shape (its support points pushed out by their radius), in the frame
    its placement maps into."""
    pts, rad = _points_and_radius(shape)
    world = pts @ placement.rotation.T + placement.translation
    if rad <= 0:
        return world
    # A sphere-swept point: add the six axis extremes.
    offs = np.concatenate([np.eye(3), -np.eye(3)]) * rad
    return (world[:, None, :] + offs[None]).reshape(-1, 3)


def _contact_elements(
    geometry: pin.GeometryModel, leg: np.ndarray, last: np.ndarray, legs: tuple[Leg, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """(contact-element flag per shape, (4, 4) contact balls) as the module docstring says."""
    element = np.zeros(geometry.ngeoms, dtype=bool)
    balls = np.zeros((4, 4))
    for i, lg in enumerate(legs):
        foot = np.asarray(lg.foot_offset, dtype=float)
        pts = []
        for g in np.flatnonzero(last & (leg == i)):
            go = geometry.geometryObjects[int(g)]
            p = _shape_points(go.geometry, go.placement)
            if np.linalg.norm(p - foot, axis=1).max() <= CONTACT_ELEMENT_RADIUS:
                element[g] = True
                pts.append(p)
        if pts:
            p = np.concatenate(pts)
            centre = (p.min(axis=0) + p.max(axis=0)) / 2
            radius = float(np.linalg.norm(p - centre, axis=1).max())
        else:  # no foot shape: the foot point itself, with a small pad
            centre, radius = foot, 0.01
        balls[i, :3] = centre
        balls[i, 3] = radius + CONTACT_BALL_MARGIN
    return element, balls


def _points_and_radius(s: Any) -> tuple[np.ndarray, float]:
    ring = np.linspace(0, 2 * math.pi, 24, endpoint=False)
    if isinstance(s, coal.Sphere):
        return np.zeros((1, 3)), float(s.radius)
    if isinstance(s, coal.Capsule):
        return np.array([[0, 0, -s.halfLength], [0, 0, s.halfLength]]), float(s.radius)
    if isinstance(s, coal.Cylinder):
        circle = np.c_[s.radius * np.cos(ring), s.radius * np.sin(ring)]
        return (
            np.concatenate([np.c_[circle, np.full(24, z)] for z in (-s.halfLength, s.halfLength)]),
            0.0,
        )
    if isinstance(s, coal.ConvexBase):
        return np.asarray(s.points(), dtype=float).reshape(-1, 3), 0.0
    return local_corners(s), 0.0  # boxes: the corners are exact; anything else: its AABB


def support_points(geometry: pin.GeometryModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (in each shape's frame) whose lowest one, less a radius, is the shape's lowest
    point in any pose: (points (P, 3), owning shape (P,), radius (P,))."""
    pts, owner, rad = [], [], []
    for g, go in enumerate(geometry.geometryObjects):
        p, r = _points_and_radius(go.geometry)
        pts.append(p)
        owner.append(np.full(len(p), g))
        rad.append(np.full(len(p), r))
    return np.concatenate(pts), np.concatenate(owner), np.concatenate(rad)


def local_corners(shape: Any) -> np.ndarray:
    shape.computeLocalAABB()
    lo, hi = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    return np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )


def _convex(shape: Any) -> Any:
    """A mesh shape as its convex hull (fast GJK against the scene), else its bounding box."""
    try:
        pts = np.asarray(shape.vertices(), dtype=float)
        hull = ConvexHull(pts)
    except (QhullError, ValueError, AttributeError):
        c = local_corners(shape)
        lo, hi = c.min(axis=0), c.max(axis=0)
        return coal.Box(*np.maximum(hi - lo, 1e-4)), (lo + hi) / 2
    return convex_from_points(pts, hull), None


def convex_from_points(pts: np.ndarray, hull: ConvexHull | None = None) -> Any:
    """A coal convex shape: the convex hull of points (QhullError for a flat set)."""
    pts = np.ascontiguousarray(pts, dtype=float)
    hull = ConvexHull(pts) if hull is None else hull
    keep = hull.vertices
    remap = np.full(len(pts), -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(hull.simplices), len(keep))
    bvh.addVertices(pts[keep])
    bvh.addTriangles(remap[hull.simplices])
    bvh.endModel()
    bvh.buildConvexRepresentation(False)
    return bvh.convex
