"""How the trunk and feet follow the terrain: trunk height and tilt from the ground under the
hips, footholds below the hips, and the swing foot's arc.

Goes past the paper, whose frame O_g takes its pitch from the path direction alone: on stairs
that pitch swings between 0° and the clamp as the lookahead crosses cells, against an 18°
slope. Here the tilt is a least-squares plane through the ground sampled around each hip
(a window half a tread long smooths the step pattern), and the trunk height is the standing
height over the mean ground under the hips. Footholds are the nominal feet in the trunk's
frame (relative to the hips), dropped onto the ground, so a pitched trunk does not drag its
feet behind the hips and its legs stay square to it."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pinocchio as pin

from .footholds import SurfaceQuery, _query


def yaw_frame(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_of(rotation: np.ndarray) -> float:
    return math.atan2(rotation[1, 0], rotation[0, 0])


class TerrainModel:
    """Ground queries around one robot's hips on one surface (stateless, thread-safe)."""

    def __init__(
        self,
        surface: SurfaceQuery,
        hips: np.ndarray,
        nominal_feet: np.ndarray,
        standing_height: float,
        max_drop: float,
        window: float,
        max_tilt: float,
    ) -> None:
        self.surface = surface
        self.hips = np.asarray(hips, dtype=float)  # (4, 3) in the trunk frame
        self.offsets = np.asarray(nominal_feet, dtype=float) - self.hips  # hip → foot
        self.standing_height = float(standing_height)
        self.max_drop = float(max_drop)
        self.window = float(window)
        self.max_tilt = float(max_tilt)
        self._samples = np.linspace(-window, window, 5)
        # Load the compiled plane kernel now (from numba's cache), not in the first plan.
        self.trunk_pose(np.zeros(2), 0.0, 0.0)

    def ground_under_hips(
        self, position: np.ndarray, yaw: float, top: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Sample the ground around each hip (level trunk at `position`, heading `yaw`):
        returns ((4, S, 3) sample points with ground z, NaN where none, (4,) mean ground)."""
        R = yaw_frame(yaw)
        hips = position + self.hips @ R.T
        pts = np.repeat(hips[:, None, :], len(self._samples), axis=1)
        pts[..., :2] += self._samples[None, :, None] * R[:2, 0]
        pts[..., 2] = top
        z = self.surface.height_below(pts.reshape(-1, 3), self.max_drop).reshape(4, -1)
        pts[..., 2] = z
        ok = np.isfinite(z)
        n = ok.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(n > 0, np.where(ok, z, 0.0).sum(axis=1) / n, np.nan)
        return pts, mean

    def trunk_pose(
        self, xy: np.ndarray, z_hint: float, yaw: float
    ) -> tuple[float, np.ndarray] | None:
        """(trunk height, rotation) standing over the ground at `xy` with heading `yaw`:
        roll and pitch from the plane through the ground around the hips (clamped), height the
        standing height above the mean ground under the hips. None where no hip finds ground.
        `z_hint`: a trunk height near the wanted level (the ground is searched below it).

        The samples, their ground and the plane are one numba call (`_plane_under_hips`):
        the numpy version of the same steps (`ground_under_hips` plus a least-squares solve)
        cost ~220 us a call, about one call per local-planner state."""
        sq = self.surface
        coef = np.empty(3)
        ok = _plane_under_hips(
            float(xy[0]), float(xy[1]), float(z_hint), float(yaw), self.hips, self._samples,
            self.max_drop, sq._tri, sq._origin, sq._cell, sq._shape, sq._starts, sq._ids, coef,
        )  # fmt: skip
        if not ok:
            return None
        pitch = -math.atan(coef[1])  # nose up on a rising slope (pinocchio: +pitch = nose down)
        roll = math.atan(coef[2])
        pitch = max(-self.max_tilt, min(self.max_tilt, pitch))
        roll = max(-self.max_tilt, min(self.max_tilt, roll))
        Rt = pin.rpy.rpyToMatrix(roll, pitch, yaw)
        ground = float(coef[0])  # the plane's height under the trunk centre
        return ground + self.standing_height / max(math.cos(pitch) * math.cos(roll), 0.5), Rt

    def foothold_candidates(
        self,
        position: np.ndarray,
        rotation: np.ndarray,
        legs: list[int],
        lead: np.ndarray,
        shifts: np.ndarray,
        edge_margin: float,
        flat_tolerance: float,
        sole: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Candidate footholds under the hips of `legs` moved by `lead`, shifted along the
        heading by `shifts`: ((len(legs), C, 3) foot points, NaN z where no ground is in
        reach; (len(legs), C) bool: the patch ± the edge margin along the heading is level).

        A foothold on a step edge puts the shank against the nosing, so callers prefer the
        first level candidate."""
        Ryaw = yaw_frame(yaw_of(rotation))
        hips = position + self.hips[legs] @ rotation.T
        # The nominal foot in the trunk's frame: on a slope the legs stay square to the trunk.
        base = hips + self.offsets[legs] @ rotation.T + lead
        heading = Ryaw[:, 0]
        probe = np.array([0.0, -edge_margin, edge_margin])
        pts = (
            base[:, None, None, :]
            + (shifts[None, :, None] + probe[None, None, :])[..., None] * heading
        )
        pts[..., 2] = hips[:, 2, None, None] + 0.02
        z = self.surface.height_below(pts.reshape(-1, 3), self.max_drop).reshape(pts.shape[:3])
        with np.errstate(invalid="ignore"):
            flat = np.all(np.isfinite(z), axis=2) & (np.ptp(z, axis=2) < flat_tolerance)
        out = pts[:, :, 0, :].copy()
        out[..., 2] = z[:, :, 0] + sole  # the foot frame sits `sole` above the ground
        return out, flat

    def footholds(self, position, rotation, legs, lead, shifts, edge_margin, flat_tolerance, sole):
        """The first level candidate per leg (else the unshifted one); NaN z where none."""
        cand, flat = self.foothold_candidates(
            position, rotation, legs, lead, shifts, edge_margin, flat_tolerance, sole
        )
        pick = np.where(flat.any(axis=1), np.argmax(flat, axis=1), 0)
        return cand[np.arange(len(legs)), pick]

    def swing_arc(
        self, lift: np.ndarray, land: np.ndarray, clearance: float, sole: float, n: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """A swing from `lift` to `land` (foot points): straight up to an apex `clearance`
        above the highest ground on the way (lift-off and touch-down included), across, and
        down. Returns (samples (n, 3) along it, the apex point above the midpoint)."""
        u = np.linspace(0.0, 1.0, 7)
        line = lift + u[:, None] * (land - lift)
        top = max(lift[2], land[2]) + 0.3
        line[:, 2] = top
        ground = self.surface.height_below(line, top - min(lift[2], land[2]) + 0.3)
        ground = np.where(np.isfinite(ground), ground + sole, -np.inf)
        apex = max(float(np.max(ground)), lift[2], land[2]) + clearance
        t = np.linspace(0.0, 1.0, n + 2)[1:-1]
        # Rise over the first 20 %, across between 20 and 80 %, down over the last 20 %.
        across = np.clip((t - 0.2) / 0.6, 0.0, 1.0)
        rise = np.clip(t / 0.2, 0.0, 1.0)
        fall = np.clip((1.0 - t) / 0.2, 0.0, 1.0)
        pts = lift + across[:, None] * (land - lift)
        z_lift = lift[2] + rise * (apex - lift[2])
        z_land = land[2] + fall * (apex - land[2])
        pts[:, 2] = np.where(t < 0.5, z_lift, z_land)
        mid = (lift + land) / 2
        mid[2] = apex
        return pts, mid


@nb.njit(cache=True, nogil=True)
def _plane_under_hips(
    x, y, z_hint, yaw, hips, samples, max_drop, tri, origin, cell, shape, starts, ids, coef
):  # pragma: no cover - numba
    """`TerrainModel.trunk_pose`'s ground plane: the ground below `samples` along the heading
    around each hip (level trunk at (x, y, z_hint), searched from 5 cm above it), and the
    least-squares plane z = c0 + c1 u + c2 v through them in the heading frame (u forward, v
    left, origin under the trunk), into `coef`. False (no plane) with fewer than 3 samples on
    ground, fewer than 2 hips with any, or a singular fit: samples on one line (the ground
    found under one side's hips only) say nothing of the tilt across it."""
    c, s = math.cos(yaw), math.sin(yaw)
    n = hips.shape[0] * samples.shape[0]
    pts = np.empty((n, 3))
    k = 0
    for i in range(hips.shape[0]):
        hx = x + c * hips[i, 0] - s * hips[i, 1]
        hy = y + s * hips[i, 0] + c * hips[i, 1]
        for j in range(samples.shape[0]):
            pts[k, 0] = hx + samples[j] * c
            pts[k, 1] = hy + samples[j] * s
            pts[k, 2] = z_hint + 0.05
            k += 1
    z = np.empty(n)
    t = np.empty(n, dtype=np.int64)
    _query(pts, max_drop, tri, origin, cell, shape, starts, ids, z, t)
    # Normal equations of the fit, summed over the samples on ground.
    s0 = su = sv = suu = suv = svv = sz = suz = svz = 0.0
    hips_on = 0
    for i in range(hips.shape[0]):
        any_on = False
        for j in range(samples.shape[0]):
            k = i * samples.shape[0] + j
            if not np.isfinite(z[k]):
                continue
            any_on = True
            dx, dy = pts[k, 0] - x, pts[k, 1] - y
            u = c * dx + s * dy
            v = -s * dx + c * dy
            s0 += 1.0
            su += u
            sv += v
            suu += u * u
            suv += u * v
            svv += v * v
            sz += z[k]
            suz += u * z[k]
            svz += v * z[k]
        if any_on:
            hips_on += 1
    if s0 < 3 or hips_on < 2:
        return False
    # Solve [[s0 su sv] [su suu suv] [sv suv svv]] coef = [sz suz svz] (Cramer's rule).
    a00, a01, a02, a11, a12, a22 = s0, su, sv, suu, suv, svv
    m00 = a11 * a22 - a12 * a12
    m01 = a02 * a12 - a01 * a22
    m02 = a01 * a12 - a02 * a11
    det = a00 * m00 + a01 * m01 + a02 * m02
    scale = abs(a00) * (abs(a11) * abs(a22) + a12 * a12) + 1e-300
    if abs(det) <= 1e-12 * scale:
        return False
    m11 = a00 * a22 - a02 * a02
    m12 = a01 * a02 - a00 * a12
    m22 = a00 * a11 - a01 * a01
    coef[0] = (m00 * sz + m01 * suz + m02 * svz) / det
    coef[1] = (m01 * sz + m11 * suz + m12 * svz) / det
    coef[2] = (m02 * sz + m12 * suz + m22 * svz) / det
    return True


__all__ = ["TerrainModel", "yaw_frame", "yaw_of"]
