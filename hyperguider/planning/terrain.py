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

import numpy as np
import pinocchio as pin

from .footholds import SurfaceQuery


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
        `z_hint`: a trunk height near the wanted level (the ground is searched below it)."""
        p = np.array([xy[0], xy[1], z_hint])
        pts, mean = self.ground_under_hips(p, yaw, z_hint + 0.05)
        flat = pts.reshape(-1, 3)
        ok = np.isfinite(flat[:, 2])
        if ok.sum() < 3 or np.isfinite(mean).sum() < 2:
            return None
        R = yaw_frame(yaw)
        local = (flat[ok] - p) @ R  # heading frame: x forward, y left
        # Least-squares plane z = c0 + c1 x + c2 y through the samples (normal equations).
        A = np.empty((len(local), 3))
        A[:, 0] = 1.0
        A[:, 1:] = local[:, :2]
        try:
            coef = np.linalg.solve(A.T @ A, A.T @ flat[ok, 2])
        except np.linalg.LinAlgError:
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
        pts = base[:, None, None, :] + (shifts[None, :, None] + probe[None, None, :])[
            ..., None
        ] * heading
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


__all__ = ["TerrainModel", "yaw_frame", "yaw_of"]
