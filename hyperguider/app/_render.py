"""Headless renders through viser's `get_render` in Chromium, made cheap for software WebGL.

Where the time went (benchmarks/bench_render.py, docs/benchmarks.md): the app's look compiles
and runs cascaded soft shadows and an environment map's PBR lighting in SwiftShader, loads
the robot as ~40 GLB files with their own materials, and every `get_render` also repaints the
page's own canvas two or three times. The "report" look turns shadows and the environment map
off (a hemisphere-like ambient light instead), draws the robot as plain meshes (no GLB, no
textures, nothing loaded asynchronously) and moves the page out of the viewport: viser stops
painting its canvas when it is out of view, while `get_render` still renders off screen.

`RenderContext` keeps one Chromium across renders, for a report that renders in a loop."""

from __future__ import annotations

import logging
import time

import numpy as np

from ..browser import BrowserNotFound, render_ready
from ._export import CHROMIUM_ARGS, RenderError, wait_for_client
from ._views import Shot

log = logging.getLogger(__name__)

LOOKS = ("report", "app")
"""report: flat lighting, plain robot, fast; app: exactly what the operator's browser shows."""

ROBOT_COLOR = (0.33, 0.33, 0.36)
"""The robot's one colour in the report look."""

OFFSCREEN_CSS = "body { transform: translateY(-100000px); }"
"""Moves viser's canvas out of view: its `inView` guard then skips painting the page (the
off-screen `get_render` capture still runs), which halves the work of every shot."""


def apply_report_look(server) -> None:
    """Lights for the report look: no shadow maps, no environment map, an ambient fill."""
    server.scene.configure_default_lights(enabled=True, cast_shadow=False)
    server.scene.configure_environment_map(None)
    server.scene.add_light_ambient("/render_ambient", intensity=1.2)


class RenderContext:
    """One headless Chromium (Playwright) for any number of renders; `close()` or `with`.

    Pass it to `render_png(..., context=ctx)` or `render_app`: renders share the browser, and
    renders of the same running app share its page (loaded, connected, shaders compiled)."""

    def __init__(self) -> None:
        try:
            exe = render_ready()
        except BrowserNotFound as exc:
            raise RenderError(str(exc)) from None
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        try:
            self.browser = self._pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        except BaseException:
            self._pw.stop()
            raise
        self.renders = 0
        """Shots taken with this context."""
        self._page = self._client = self._server = self._url = None

    def close(self) -> None:
        if self._pw is None:
            return
        self._close_page()
        try:
            self.browser.close()
        finally:
            self._pw.stop()
            self._pw = None

    def __enter__(self) -> RenderContext:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def shoot(
        self,
        server,
        url: str,
        shot: Shot,
        width: int,
        height: int,
        *,
        offscreen: bool = True,
        settle: int = 4,
        timeout: float = 300.0,
    ) -> np.ndarray:
        """An (H, W, 4) RGBA frame of the page at `url` (served by `server`) from `shot`:
        rendered again until two frames agree, so meshes still loading have arrived. The page
        stays open for the next shot of the same server."""
        client = self._client_for(server, url, width, height, offscreen)
        img = settled_render(client, shot, width, height, settle=settle, timeout=timeout)
        self.renders += 1
        return img

    def _client_for(self, server, url: str, width: int, height: int, offscreen: bool):
        page = self._page
        if page is not None:
            alive = self._client is not None and self._client.client_id in server.get_clients()
            if self._server is server and self._url == url and alive:
                if page.viewport_size != {"width": int(width), "height": int(height)}:
                    page.set_viewport_size({"width": int(width), "height": int(height)})
                return self._client
            self._close_page()
        known = set(server.get_clients())
        t0 = time.perf_counter()
        page = self.browser.new_page(viewport={"width": int(width), "height": int(height)})
        try:
            page.goto(url)
            if offscreen:
                page.add_style_tag(content=OFFSCREEN_CSS)
            client = wait_for_client(server, timeout=60.0, known=known)
        except BaseException:
            page.close()
            raise
        log.info("page loaded and connected in %.1f s", time.perf_counter() - t0)
        self._page, self._client, self._server, self._url = page, client, server, url
        return client

    def _close_page(self) -> None:
        if self._page is not None:
            try:
                self._page.close()
            except Exception:  # a browser that already went away
                log.debug("closing a render page failed", exc_info=True)
        self._page = self._client = self._server = self._url = None


def settled_render(
    client, shot: Shot, width: int, height: int, *, settle: int = 4, timeout: float = 300.0
) -> np.ndarray:
    """Frames from `client` at `shot` until two agree (at most `settle`). Never call from an
    async callback."""
    prev = img = None
    wxyz, pos = shot.wxyz(), np.asarray(shot.position, float)
    for _ in range(max(1, settle)):
        t0 = time.perf_counter()
        img = client.get_render(
            height=int(height),
            width=int(width),
            wxyz=wxyz,
            position=pos,
            fov=float(shot.fov),
            transport_format="png",
            timeout=timeout,
        )
        log.info("get_render %dx%d took %.2f s", width, height, time.perf_counter() - t0)
        if img is None or img.size == 0:
            raise RenderError("the browser returned an empty frame")
        if prev is not None and prev.shape == img.shape:
            if float(np.abs(prev.astype(np.int16) - img.astype(np.int16)).mean()) < 0.05:
                break
        prev = img
    return img


__all__ = ["LOOKS", "OFFSCREEN_CSS", "RenderContext", "apply_report_look", "settled_render"]
