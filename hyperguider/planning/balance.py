"""Quasi-static balance: the centre of mass, projected along gravity, inside the support
polygon of the standing feet, with a margin.

A one-leg-at-a-time crawl is a quasi-static gait: at any pace it implies, a robot whose centre
of mass lies outside the polygon of its standing feet tips over its open side. The polygon is
the convex hull of the standing feet's xy (world z is along gravity); the margin is the signed
distance from the centre of mass to its nearest edge, positive inside.

The default margin is 2 cm. It shrinks with the stance where the stance is small: never more
than a quarter of the smallest inradius of the nominal support triangles (the three feet that
stay while one swings), so a robot whose triangles are under 8 cm across their incircle gets
a proportionally smaller margin. Every built-in robot's smallest inradius is at least 8.8 cm
(go1, a1), so all of them get the full 2 cm."""

from __future__ import annotations

import numba as nb
import numpy as np

MARGIN_FRACTION = 0.25
"""The margin never exceeds this fraction of the smallest nominal support triangle's
inradius."""


@nb.njit(cache=True)
def _hull(pts: np.ndarray) -> np.ndarray:  # pragma: no cover - numba
    """Counter-clockwise convex hull (h, 2) of a few xy points (Andrew's monotone chain)."""
    n = pts.shape[0]
    order = np.argsort(pts[:, 0] + 1e-9 * pts[:, 1])
    p = pts[order]
    out = np.empty((2 * n + 1, 2))
    k = 0
    for rnd in range(2):
        start = k
        for m in range(n):
            i = m if rnd == 0 else n - 1 - m
            while k >= start + 2:
                ox, oy = out[k - 2, 0], out[k - 2, 1]
                ax, ay = out[k - 1, 0], out[k - 1, 1]
                if (ax - ox) * (p[i, 1] - oy) - (ay - oy) * (p[i, 0] - ox) > 1e-12:
                    break
                k -= 1
            out[k, 0], out[k, 1] = p[i, 0], p[i, 1]
            k += 1
        k -= 1  # the last point of each chain starts the other
    return out[: max(k, 0)].copy()


@nb.njit(cache=True)
def _distances(hull, c0, c1, normals):  # pragma: no cover - numba
    """Signed distance of (c0, c1) inside each edge of a counter-clockwise hull; fills the
    edges' inward unit normals."""
    h = hull.shape[0]
    d = np.empty(h)
    for e in range(h):
        ax, ay = hull[e, 0], hull[e, 1]
        bx, by = hull[(e + 1) % h, 0], hull[(e + 1) % h, 1]
        nx, ny = -(by - ay), bx - ax  # left of a counter-clockwise edge: inside
        length = np.sqrt(nx * nx + ny * ny)
        if length < 1e-12:
            length = 1e-12
        nx, ny = nx / length, ny / length
        normals[e, 0], normals[e, 1] = nx, ny
        d[e] = nx * (c0 - ax) + ny * (c1 - ay)
    return d


@nb.njit(cache=True)
def _inward(pts, c0, c1, margin):  # pragma: no cover - numba
    """Alternating projections of (c0, c1) onto the edges' half planes shrunk by margin."""
    out = np.zeros(2)
    hull = _hull(pts)
    if hull.shape[0] < 3:
        return out
    normals = np.empty((hull.shape[0], 2))
    x, y = c0, c1
    for _ in range(12):
        d = _distances(hull, x, y, normals)
        k = np.argmin(d)
        short = margin - d[k]
        if short <= 1e-9:
            break
        x += short * normals[k, 0]
        y += short * normals[k, 1]
    out[0], out[1] = x - c0, y - c1
    return out


@nb.njit(cache=True)
def _margin(pts: np.ndarray, c0: float, c1: float) -> float:  # pragma: no cover - numba
    hull = _hull(pts)
    if hull.shape[0] < 3:
        return -np.inf
    normals = np.empty((hull.shape[0], 2))
    return np.min(_distances(hull, c0, c1, normals))


def _xy(feet: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(feet, dtype=np.float64)[:, :2])


def support_margin(feet: np.ndarray, com: np.ndarray) -> float:
    """Signed distance (m) from the centre of mass's xy to the nearest edge of the convex
    hull of the feet's xy: positive inside. −inf with fewer than three distinct feet."""
    return float(_margin(_xy(feet), float(com[0]), float(com[1])))


def inward(feet: np.ndarray, com: np.ndarray, margin: float) -> np.ndarray:
    """(2,) the shortest xy move (approximately: alternating projections onto the edges' half
    planes) that puts `com` at least `margin` inside the feet's polygon; zero when it already
    is. With fewer than three feet: toward their centroid."""
    pts = _xy(feet)
    c = np.asarray(com, dtype=float)
    if not np.isfinite(_margin(pts, 0.0, 0.0)):
        return pts.mean(axis=0) - c[:2]
    return _inward(pts, float(c[0]), float(c[1]), float(margin))


def stance_margin(nominal_feet: np.ndarray, cap: float) -> float:
    """The balance margin for a robot: `cap`, but at most MARGIN_FRACTION of the smallest
    inradius of the support triangles its nominal feet (4, 3) make with one foot lifted."""
    f = np.asarray(nominal_feet, dtype=float)[:, :2]
    radii = []
    for k in range(len(f)):
        t = np.delete(f, k, axis=0)
        area = 0.5 * abs(
            (t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) - (t[1, 1] - t[0, 1]) * (t[2, 0] - t[0, 0])
        )
        perimeter = sum(np.linalg.norm(t[i] - t[(i + 1) % 3]) for i in range(3))
        radii.append(2.0 * area / max(perimeter, 1e-12))
    return float(min(cap, MARGIN_FRACTION * min(radii)))


__all__ = ["MARGIN_FRACTION", "inward", "stance_margin", "support_margin"]
