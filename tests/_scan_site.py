"""The small site the scan-format tests write in each format (a 2 x 1 m floor and a crate),
its scene, the plan through it, and the one-line error check."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh
from _scene_files import box, sampled_scan

from hyperguider.errors import SceneError
from hyperguider.scene import load_scene
from hyperguider.session import Session

CRATE = ((0.7, 0.25), (0.15, 0.25))
"""(centre, half extents) in x, y of the crate the path must go round."""
BOUNDS = [[-0.3, -0.5, -0.1], [1.7, 0.5, 0.4]]
"""The site's bounds, m."""


def site() -> list[trimesh.Trimesh]:
    """A 2 x 1 m floor (top at z = 0) and a 0.4 m crate on its +y half."""
    (cx, cy), (hx, hy) = CRATE
    return [box([0.7, 0.0, -0.05], [2.0, 1.0, 0.1]), box([cx, cy, 0.2], [2 * hx, 2 * hy, 0.4])]


def site_points(n: int = 20000, seed: int = 0) -> np.ndarray:
    pts, _ = sampled_scan(site(), n, noise=0.003, outliers=0, seed=seed)
    return pts


def scene_with(folder, keys: str, start_z: float = 0.28):
    toml = folder / "site.toml"
    toml.write_text(
        f"[scene]\nstart = {{position = [0.0, -0.2, {start_z}]}}\n"
        f'goal = {{position = [1.45, 0.2, {start_z}]}}\n[[scan]]\nname = "site"\n{keys}\n'
    )
    return load_scene(toml)


def plans_round_the_crate(scene, floor: float = 0.0) -> None:
    """The floor is where the points say, and the global path reaches the goal round the
    crate (never over it)."""
    with Session(scene, autoplan=False) as session:
        world = session.world
        z = world.surface.height_below(np.array([[0.2, -0.3, 0.5], [1.3, 0.3, 0.5]]), 1.0)
        np.testing.assert_allclose(z, floor, atol=0.015)
        plan = session.plan_global()
        assert not plan.partial
        xy = world.spec.index_to_world(plan.cells)[:, :2]
        np.testing.assert_allclose(xy[-1], [1.45, 0.2], atol=0.06)
        (cx, cy), (hx, hy) = CRATE
        assert not np.any((np.abs(xy[:, 0] - cx) < hx) & (np.abs(xy[:, 1] - cy) < hy))


def one_line_error(match: str, fn, *args) -> str:
    with pytest.raises(SceneError, match=match) as info:
        fn(*args)
    text = str(info.value)
    assert "\n" not in text and "site.toml: scan[0]." in text, text
    return text


def quat_wxyz(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
