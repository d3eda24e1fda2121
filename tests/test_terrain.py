"""The trunk's pose over the terrain (`planning.terrain`): the plane kernel against a plain
least-squares fit of the same ground samples."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hyperguider import Session


@pytest.fixture(scope="module")
def terrain():
    with Session("stairs10", autoplan=False) as s:
        yield s.world.local_planner(s.params).terrain


def _reference(t, xy, z_hint, yaw):
    """trunk_pose as numpy computes it from `ground_under_hips` (lstsq on the samples); None
    where fewer than two hips find ground or the samples lie on one line."""
    p = np.array([xy[0], xy[1], z_hint])
    pts, mean = t.ground_under_hips(p, yaw, z_hint + 0.05)
    flat = pts.reshape(-1, 3)
    ok = np.isfinite(flat[:, 2])
    if ok.sum() < 3 or np.isfinite(mean).sum() < 2:
        return None
    c, s = math.cos(yaw), math.sin(yaw)
    local = (flat[ok] - p) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    A = np.c_[np.ones(len(local)), local[:, :2]]
    coef, _, rank, _ = np.linalg.lstsq(A, flat[ok, 2], rcond=None)
    if rank < 3:  # the samples on one line (only one side's hips on ground): no tilt across
        return None
    pitch = float(np.clip(-math.atan(coef[1]), -t.max_tilt, t.max_tilt))
    roll = float(np.clip(math.atan(coef[2]), -t.max_tilt, t.max_tilt))
    z = coef[0] + t.standing_height / max(math.cos(pitch) * math.cos(roll), 0.5)
    return z, pin.rpy.rpyToMatrix(roll, pitch, yaw)


def test_trunk_pose_is_the_least_squares_plane_of_the_ground_samples(terrain):
    rng = np.random.default_rng(1)
    seen = lines = 0
    for _ in range(600):  # over the stairs, on and off them, at any heading
        xy = rng.uniform([-2.5, -1.5], [4.5, 1.5])
        z_hint, yaw = rng.uniform(0.2, 1.8), rng.uniform(-math.pi, math.pi)
        got, ref = terrain.trunk_pose(xy, z_hint, yaw), _reference(terrain, xy, z_hint, yaw)
        assert (got is None) == (ref is None)
        lines += got is None and bool(np.isfinite(terrain.ground_under_hips(
            np.r_[xy, z_hint], yaw, z_hint + 0.05)[1]).sum() >= 2)  # fmt: skip
        if got is not None:
            seen += 1
            assert abs(got[0] - ref[0]) < 1e-9 and np.allclose(got[1], ref[1], atol=1e-9)
    assert seen > 60 and lines > 0  # both cases met
