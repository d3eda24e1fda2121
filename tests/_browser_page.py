"""Pages on the operator app in a headless Chromium, shared by the browser test files: open
one and wait for its viser client, point its camera, wait on the app's state, and measure how
much of a render is not background."""

from __future__ import annotations

import time

import numpy as np

from hyperguider.app._export import wait_for_client

VIEW = {"width": 1000, "height": 700}


def open_page(browser, app, view: dict = VIEW):
    """A new page on `app` and the viser client it became."""
    known = set(app.server.get_clients())
    page = browser.new_page(viewport=view)
    page.goto(app.url)
    client = wait_for_client(app.server, timeout=60, known=known)
    return page, client


def look(client, target, offset=(-0.6, -1.0, 0.8)) -> None:
    """Point the client's camera at `target` from `target + offset`."""
    client.camera.up_direction = (0.0, 0.0, 1.0)
    client.camera.position = tuple(np.asarray(target, float) + offset)
    client.camera.look_at = tuple(np.asarray(target, float))
    # A render is a barrier: the page has applied the camera once it answers.
    client.get_render(height=60, width=80, timeout=120)
    time.sleep(0.5)


def wait(pred, timeout: float = 30.0) -> bool:
    """Poll `pred` until it holds (True) or `timeout` seconds passed (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


def busy(img: np.ndarray) -> float:
    """Fraction of pixels that are not the (transparent or white) background."""
    rgb = img[:, :, :3].astype(int)
    alpha = img[:, :, 3] if img.shape[2] == 4 else np.full(img.shape[:2], 255)
    return float(np.mean((alpha > 0) & (np.abs(rgb - 255).sum(axis=2) > 30)))
