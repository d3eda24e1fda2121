"""Headless Chromium pages on the XR client, optionally with Meta's iwer emulating a Quest 3.

iwer is a dev dependency of web/ (package-lock.json); `ensure_node_modules` runs `npm ci` there
when node_modules is missing (CI has the npm registry). The shipped bundle never contains iwer:
it is injected as an init script, so it replaces navigator.xr before the client's code runs.
"""

from __future__ import annotations

import fcntl
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

WEB = Path(__file__).resolve().parents[1] / "web"

_INSTALL = """
;(() => {
  const device = new IWER.XRDevice(IWER.metaQuest3);
  device.installRuntime({ forceInstall: true });
  window.__iwer = device;
})();
"""


def ensure_node_modules() -> Path:
    """web/node_modules from the lockfile (npm ci) when it is not there yet. Under xdist two
    workers may ask at once, and `npm ci` first deletes node_modules: one installs while the
    other waits on a file lock, then finds it there."""
    marker = WEB / "node_modules" / "iwer" / "build" / "iwer.min.js"
    if not marker.exists():
        npm = shutil.which("npm")
        if npm is None:
            raise RuntimeError("npm is needed for the XR browser tests (Node 20 + npm)")
        with open(WEB / ".npm-ci.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not marker.exists():
                subprocess.run(
                    [npm, "ci", "--no-audit", "--no-fund"], cwd=WEB, check=True, timeout=600
                )
    return WEB / "node_modules"


def iwer_script() -> str:
    js = (ensure_node_modules() / "iwer" / "build" / "iwer.min.js").read_text()
    return js + _INSTALL


def wait_js(page, expr: str, timeout: float = 60.0, poll: float = 0.05):
    """Poll a JS expression until it is truthy; returns its value (AssertionError on timeout)."""
    deadline = time.monotonic() + timeout
    while True:
        value = page.evaluate(
            f"() => {{ try {{ return ({expr}); }} catch (e) {{ return null; }} }}"
        )
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {expr}")
        time.sleep(poll)


def open_xr(browser, url: str, *, emulate: bool = True, width: int = 900, height: int = 700):
    """A page on the XR client, connected, with the scene and the first result on show."""
    page = browser.new_page(viewport={"width": width, "height": height})
    if emulate:
        page.add_init_script(script=iwer_script())
    page.goto(url)
    wait_js(page, "window.__hgxr && __hgxr.version >= 0 && __hgxr.state", timeout=120)
    return page


def aim(origin, target) -> list[float]:
    """Quaternion (x, y, z, w) that turns a controller's -z (its ray) from origin to target."""
    d = np.asarray(target, float) - np.asarray(origin, float)
    d /= np.linalg.norm(d)
    f = np.array([0.0, 0.0, -1.0])
    axis = np.cross(f, d)
    s, c = np.linalg.norm(axis), float(f @ d)
    if s < 1e-9:
        return [0.0, 0.0, 0.0, 1.0] if c > 0 else [0.0, 1.0, 0.0, 0.0]
    axis /= s
    half = np.arctan2(s, c) / 2
    return [*(axis * np.sin(half)).tolist(), float(np.cos(half))]


def set_controller(page, hand: str, position, quaternion=None) -> None:
    q = quaternion if quaternion is not None else [0.0, 0.0, 0.0, 1.0]
    page.evaluate(
        "([h, p, q]) => { const c = __iwer.controllers[h]; c.position.set(...p);"
        " c.quaternion.set(...q); }",
        [hand, [float(v) for v in position], [float(v) for v in q]],
    )


def button(page, hand: str, name: str, value: float) -> None:
    page.evaluate(
        "([h, n, v]) => __iwer.controllers[h].updateButtonValue(n, v)", [hand, name, float(value)]
    )


def frames(page, n: int = 3) -> None:
    """Let the emulated headset run n XR frames (iwer applies input at the next frame)."""
    page.evaluate(
        "(n) => new Promise((ok) => { let k = 0; const s = __hgxr.app.renderer.xr.getSession();"
        " const f = () => (++k >= n ? ok() : s.requestAnimationFrame(f));"
        " s.requestAnimationFrame(f); })",
        n,
    )


def point_and_click(page, hand: str, origin, target_xr, *, hold: int = 2) -> None:
    """Aim `hand` from origin at an XR-space point and pull the trigger once."""
    set_controller(page, hand, origin, aim(origin, target_xr))
    frames(page, 2)
    button(page, hand, "trigger", 1.0)
    frames(page, hold)
    button(page, hand, "trigger", 0.0)
    frames(page, 2)
