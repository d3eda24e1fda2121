"""Shared by the view benchmarks: an operator app on a scene, a headless Chromium page on it
(Playwright, software WebGL, fixed pixel ratio), and an in-page counter of rendered frames.

viser renders on demand (frameloop "demand": a frame per change plus 250 ms of settling), so
frames are counted where three.js clears the canvas, once per animation frame, while the
camera is kept moving from the server, as an operator orbiting the view would."""

from __future__ import annotations

import contextlib
import datetime
import math
import os
import platform
import threading
import time
from collections.abc import Iterator

import numpy as np

from hyperguider.app import OperatorApp
from hyperguider.app._export import CHROMIUM_ARGS, default_camera, wait_for_client
from hyperguider.browser import render_ready

FRAME_COUNTER = """(() => {
  window.__hgFrames = 0; window.__hgFrameTimes = [];
  let drew = false;
  const wrap = (proto) => {
    const clear = proto.clear;
    proto.clear = function (mask) { drew = true; return clear.call(this, mask); };
  };
  wrap(WebGL2RenderingContext.prototype); wrap(WebGLRenderingContext.prototype);
  const tick = () => {
    if (drew) {
      drew = false; window.__hgFrames += 1;
      const t = performance.timeOrigin + performance.now();
      window.__hgFrameTimes.push(t);
      if (window.__hgFrameTimes.length > 4000) window.__hgFrameTimes.splice(0, 2000);
    }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
})();"""
"""Counts animation frames in which the page drew (an init script, before viser's own)."""


def machine() -> str:
    load = os.getloadavg()
    return (
        f"{platform.node()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, load {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}, "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC"
    )


def load1() -> float:
    return os.getloadavg()[0]


@contextlib.contextmanager
def app_and_page(
    scene: str, *, width: int = 1000, height: int = 700, **app_kw
) -> Iterator[tuple[OperatorApp, object, object]]:
    """(app, page, client): the app on `scene` with one Chromium page connected."""
    from playwright.sync_api import sync_playwright

    app = OperatorApp(scene, port=0, **app_kw)
    try:
        assert app.wait_drawn(600), "the first plan did not finish"
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=render_ready(), args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport={"width": width, "height": height})
                page.add_init_script(FRAME_COUNTER)
                sep = "&" if "?" in app.url else "?"  # the URL carries the gate's token
                page.goto(f"{app.url}{sep}fixedDpr=1")
                client = wait_for_client(app.server, timeout=120)
                yield app, page, client
            finally:
                browser.close()
    finally:
        app.close()


def settle(client, seconds: float = 1.0) -> None:
    """Let the page take in what was sent: a render answered is a barrier, then a pause."""
    client.get_render(height=60, width=80, timeout=300)
    time.sleep(seconds)


@contextlib.contextmanager
def orbiting(client, scene, period_s: float = 8.0, hz: float = 20.0) -> Iterator[None]:
    """Keep the client's camera circling the scene's default view (every update asks the page
    for frames), until the block ends."""
    pos, look = default_camera(scene)
    offset = np.asarray(pos) - np.asarray(look)
    r, z = float(np.hypot(offset[0], offset[1])), float(offset[2])
    a0 = math.atan2(offset[1], offset[0])
    stop = threading.Event()

    def run() -> None:
        t0 = time.monotonic()
        while not stop.is_set():
            a = a0 + 0.35 * math.sin(2 * math.pi * (time.monotonic() - t0) / period_s)
            client.camera.position = tuple(np.asarray(look) + [r * math.cos(a), r * math.sin(a), z])
            client.camera.look_at = tuple(look)
            stop.wait(1.0 / hz)

    client.camera.up_direction = (0.0, 0.0, 1.0)
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def measure_fps(page, client, scene, seconds: float) -> float:
    """Frames the page drew per second while the camera orbits."""
    with orbiting(client, scene):
        time.sleep(1.0)  # the loop is running
        f0, t0 = page.evaluate("() => window.__hgFrames"), time.monotonic()
        time.sleep(seconds)
        f1, t1 = page.evaluate("() => window.__hgFrames"), time.monotonic()
    return (f1 - f0) / (t1 - t0)


__all__ = ["app_and_page", "load1", "machine", "measure_fps", "orbiting", "settle"]
