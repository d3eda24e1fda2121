"""Render and export: PNG screenshots through a browser's renderer, the offline HTML snapshot,
a good default camera, and headless Chromium (Playwright) for
`render_png` and the browser tests."""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import numpy as np

from ..browser import BrowserNotFound, find_chromium
from ..errors import HyperGuiderError

log = logging.getLogger(__name__)

CAMERA_FOV = math.radians(50.0)
"""Vertical field of view the app gives its cameras."""
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


class RenderError(HyperGuiderError):
    """A screenshot could not be made (no browser, no client, the render timed out)."""


def chromium_path() -> str | None:
    """The Chromium `hyperguider.browser.find_chromium` finds; None when there is none."""
    try:
        return find_chromium()
    except BrowserNotFound:
        return None


def default_camera(scene, fov: float = math.radians(50.0)) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) seeing the whole scene from behind the start, above and to the side,
    for a camera of vertical field of view `fov` (viser's default is 75 degrees)."""
    lo, hi = scene.bounds()
    center = (lo + hi) / 2
    start, goal = np.asarray(scene.start.position), np.asarray(scene.goal.position)
    pts = np.array([lo, hi, start, goal])
    radius = float(np.max(np.linalg.norm(pts - center, axis=1)))
    along = goal[:2] - start[:2]
    n = float(np.linalg.norm(along))
    along = along / n if n > 1e-6 else np.array([1.0, 0.0])
    side = np.array([-along[1], along[0]])
    direction = np.array([*(-0.45 * along - 0.8 * side), 0.8])
    direction /= np.linalg.norm(direction)
    distance = radius / math.tan(fov / 2) * 0.85
    return center + direction * distance, center


def project(camera, points: np.ndarray) -> np.ndarray:
    """World points → canvas pixels (x right, y down) with a client's camera (viser's camera
    frame is OpenCV's: +z looks forward, +x right, +y down)."""
    import viser.transforms as vtf

    R = vtf.SO3(np.asarray(camera.wxyz)).as_matrix()
    p = (np.asarray(points, float).reshape(-1, 3) - np.asarray(camera.position)) @ R
    h = float(camera.image_height)
    w = float(camera.image_width)
    f = (h / 2) / math.tan(float(camera.fov) / 2)
    return np.column_stack([w / 2 + f * p[:, 0] / p[:, 2], h / 2 + f * p[:, 1] / p[:, 2]])


def write_png(image: np.ndarray, out: Path, background=(255, 255, 255)) -> Path:
    """Write an (H, W, 3|4) uint8 image; RGBA is put over `background` (viser renders PNG with
    a transparent sky)."""
    from PIL import Image

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise RenderError(f"unexpected render shape {img.shape}")
    if img.shape[2] == 4:
        a = img[:, :, 3:4].astype(float) / 255.0
        img = (img[:, :, :3] * a + np.asarray(background, float) * (1 - a)).round().astype(np.uint8)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(out, optimize=True)
    return out


def render_client(
    client, width: int, height: int, *, timeout: float = 60.0, settle: int = 4
) -> np.ndarray:
    """A frame from a connected client, rendered again until two frames agree (meshes that
    load asynchronously, like the robot's, have arrived). Never call from an async callback."""
    prev = None
    img = None
    for _ in range(max(1, settle)):
        t0 = time.perf_counter()
        img = client.get_render(height=height, width=width, transport_format="png", timeout=timeout)
        log.info("get_render %dx%d took %.2f s", width, height, time.perf_counter() - t0)
        if prev is not None and prev.shape == img.shape:
            if float(np.abs(prev.astype(np.int16) - img.astype(np.int16)).mean()) < 0.05:
                break
        prev = img
        time.sleep(0.4)
    return img


def wait_for_client(server, timeout: float = 30.0, known=()) -> object:
    """The first client to connect (other than `known` ids) with its camera reported."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for cid, client in server.get_clients().items():
            if cid in known:
                continue
            try:
                client.camera.update_timestamp  # noqa: B018 - raises until the camera is known
            except AssertionError:
                continue
            return client
        time.sleep(0.05)
    raise RenderError(f"no browser connected within {timeout:.0f} s")
