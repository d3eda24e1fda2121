"""What of a leg may stand on the ground (its *sole*), and when a contact of it is the foot
standing rather than a collision.

A leg's sole is its contact element (`robot.geometry`) plus the *tip* of every last-link
shape that reaches into the foot's contact ball: such a shank is cut in two by a plane across
the shank at the top of the ball. The tip joins the sole; the rest of the shank is checked
like any other shape, with no contact forgiven, so a shank touching a nosing higher up is a
collision however many contacts the same shank also has near the foot (issue 20: on a dense
mesh, forgiven contacts near the foot filled coal's 4-contact quota and hid that one).

A sole contact is the foot standing when the foot stands (not in swing), the contact is with
the scene (never a virtual obstacle), it lies inside the foot patch (the contact ball around
the planned foothold: IK puts the foot point on the foothold, and the ball is fixed to the foot
point) and the scene triangle touched is within `MAX_STANDING_TILT_DEG` of level. The
triangle's own normal is used, not coal's contact normal: a sphere a few millimetres into a
finely tessellated floor touches the neighbouring triangles at their edges, where the contact
normal leans far from up although the surface is flat. A foot against a riser or a wall, over
a nosing (touching the riser's triangle too), or touching a virtual box is a collision."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from hyperguider.robot.geometry import convex_from_points, local_corners

MAX_STANDING_TILT_DEG = 30.0
"""A scene triangle leaning more than this from level is not what a foot stands on: on a
surface that steep a foot slips (a friction cone of μ ≈ 0.58), and risers and walls are near
90°."""
COS_STANDING_TILT = math.cos(math.radians(MAX_STANDING_TILT_DEG))

MAX_STANCE_SOLE_DEPTH = 0.003
"""The crawl refuses a planted sole deeper than this in the ground (m): as the shank tilts in
stance, a foot whose contact ball is not centred on the foot point (ANYmal's) sinks, and the
validator's `foot_in_wall` allows 5 mm; refusing at 3 mm lets learning move away first."""

_RING = 32  # sides of the polygon standing in for a round shape's cross section


@dataclass(frozen=True, eq=False)
class CheckedShapes:
    """The shapes collided against the world: the robot's shapes with shanks cut at the foot."""

    model: pin.GeometryModel
    links: tuple[str, ...]
    leg: np.ndarray
    """(S,) leg index per shape, -1 for the trunk."""
    sole: np.ndarray
    """(S,) bool: the shape is part of its leg's sole (contact element or shank tip)."""


def checked_shapes(
    geometry: pin.GeometryModel,
    links: tuple[str, ...],
    leg: np.ndarray,
    element: np.ndarray,
    on_last: np.ndarray,
    balls: np.ndarray,
    foot_offsets: np.ndarray,
) -> CheckedShapes:
    """Every shape of `geometry`, each non-element last-link shape that reaches into its foot's
    contact ball (`balls`, (4, 4) in the last joint's frame) cut in two across the shank."""
    out = pin.GeometryModel()
    names: list[str] = []
    legs: list[int] = []
    sole: list[bool] = []

    def add(go: Any, shape: Any, placement: pin.SE3, suffix: str, is_sole: bool, g: int) -> None:
        obj = pin.GeometryObject(go.name + suffix, go.parentJoint, go.parentFrame, placement, shape)
        out.addGeometryObject(obj)
        names.append(links[g])
        legs.append(int(leg[g]))
        sole.append(is_sole)

    for g, go in enumerate(geometry.geometryObjects):
        i = int(leg[g])
        if element[g] or not on_last[g]:
            add(go, go.geometry, go.placement, "", bool(element[g]), g)
            continue
        ball = balls[i]
        foot = np.asarray(foot_offsets[i], dtype=float)
        # Across the shank: the plane normal to the foot → last joint direction, through the
        # top of the contact ball.
        u = -foot / max(float(np.linalg.norm(foot)), 1e-9)
        level = float(ball[:3] @ u + ball[3])
        pts = polytope_points(go.geometry) @ go.placement.rotation.T + go.placement.translation
        s = pts @ u
        if s.min() >= level:  # the shank ends above the ball: unchanged
            add(go, go.geometry, go.placement, "", False, g)
            continue
        tip, upper = _split(pts, u, level)
        if upper is not None:
            add(go, convex_from_points(upper), pin.SE3.Identity(), "/shank", False, g)
        if tip is not None:
            add(go, convex_from_points(tip), pin.SE3.Identity(), "/tip", True, g)
    return CheckedShapes(out, tuple(names), np.array(legs), np.array(sole, dtype=bool))


def polytope_points(shape: Any) -> np.ndarray:
    """Vertices of a convex polytope containing `shape` (exact for boxes and convex meshes;
    round shapes by circumscribed polygons), in the shape's frame."""
    ring = np.linspace(0.0, 2.0 * math.pi, _RING, endpoint=False)
    grow = 1.0 / math.cos(math.pi / _RING)
    circle = np.c_[np.cos(ring), np.sin(ring)] * grow
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    if isinstance(shape, coal.Cylinder):
        r, h = float(shape.radius), float(shape.halfLength)
        return np.concatenate([np.c_[circle * r, np.full(_RING, z)] for z in (-h, h)])
    if isinstance(shape, (coal.Capsule, coal.Sphere)):
        r = float(shape.radius)
        h = float(shape.halfLength) if isinstance(shape, coal.Capsule) else 0.0
        # Circles of latitude, each polygon grown to contain its band of the sphere.
        lat = np.linspace(-math.pi / 2, math.pi / 2, 9)
        band = 1.0 / math.cos(math.pi / 16)
        out = []
        for a in lat:
            z, rho = r * math.sin(a) * band, r * math.cos(a) * band
            for zc in (-h, h):
                out.append(np.c_[circle * rho, np.full(_RING, zc + z)])
        return np.concatenate(out)
    if isinstance(shape, coal.ConvexBase):
        return np.asarray(shape.points(), dtype=float).reshape(-1, 3)
    return local_corners(shape)  # anything else: its bounding box


def _split(
    pts: np.ndarray, u: np.ndarray, level: float
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The convex hull of `pts` cut by the plane x·u = level: (points of the part below,
    points of the part above), None for an empty or flat part. Every segment between two
    points on opposite sides crosses the plane inside the hull, and the hull's edges are among
    those segments, so the crossings with the points on one side span exactly that part."""
    s = pts @ u - level
    below, above = pts[s < 0], pts[s > 0]
    sb, sa = s[s < 0], s[s > 0]
    t = sb[:, None] / (sb[:, None] - sa[None, :])
    cross = below[:, None, :] + t[..., None] * (above[None, :, :] - below[:, None, :])
    cross = np.concatenate([cross.reshape(-1, 3), pts[s == 0]])
    lower = np.concatenate([below, cross]) if len(below) else None
    upper = np.concatenate([above, cross]) if len(above) else None
    return _solid(lower), _solid(upper)


def _solid(pts: np.ndarray | None) -> np.ndarray | None:
    """The points if they span a volume (thicker than 0.1 mm), else None."""
    if pts is None or len(pts) < 4:
        return None
    centred = pts - pts.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-4 * math.sqrt(len(pts)):
        return None
    return pts


def standing_contact(
    point: np.ndarray, face_normal: np.ndarray, centre: np.ndarray, r2: float
) -> bool:
    """Whether a sole contact with a scene triangle is the foot standing: the contact point
    (world) inside the foot's contact ball (world centre, squared radius) and the triangle's
    unit normal within MAX_STANDING_TILT_DEG of vertical, either way up (scenes come with
    double-sided and downward-facing floors). A degenerate triangle (zero normal) adds no
    surface of its own: its contacts are those of the triangles it lies on."""
    if abs(float(face_normal[2])) < COS_STANDING_TILT and face_normal.any():
        return False
    d = point - centre
    return float(d @ d) <= r2
