"""Finding a headless Chromium for `hyperguider render` and the browser tests, without
starting anything: a missing Playwright or browser is reported within a second, naming every
place that was looked at.

Order: $HYPERGUIDER_CHROMIUM; Playwright's own Chromium where `playwright install chromium`
put one ($PLAYWRIGHT_BROWSERS_PATH or ~/.cache/ms-playwright); then `chromium`,
`chromium-browser` and `google-chrome` on PATH.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from pathlib import Path

from .errors import HyperGuiderError

ENV_VAR = "HYPERGUIDER_CHROMIUM"
ON_PATH = ("chromium", "chromium-browser", "google-chrome")
_PLAYWRIGHT_BINARIES = (
    "chromium-*/chrome-linux*/chrome",
    "chromium-*/chrome-mac*/Chromium.app/Contents/MacOS/Chromium",
    "chromium-*/chrome-win*/chrome.exe",
    "chromium_headless_shell-*/chrome-*/headless_shell",
)


class BrowserNotFound(HyperGuiderError):
    """No usable headless Chromium, or no Playwright to drive it."""


def playwright_browsers_dir() -> Path:
    """Where `playwright install` puts its browsers."""
    env = os.environ.get("PLAYWRIGHT_BROWSERS_PATH")
    if env and env != "0":
        return Path(env).expanduser()
    return Path.home() / ".cache" / "ms-playwright"


def _playwright_chromium() -> Path | None:
    root = playwright_browsers_dir()
    for pattern in _PLAYWRIGHT_BINARIES:
        found = sorted(root.glob(pattern), reverse=True)  # the newest revision first
        for exe in found:
            if exe.is_file() and os.access(exe, os.X_OK):
                return exe
    return None


def find_chromium() -> str:
    """The Chromium executable to drive, in the order of the module docstring."""
    env = os.environ.get(ENV_VAR)
    if env:
        if Path(env).is_file() and os.access(env, os.X_OK):
            return env
        raise BrowserNotFound(f"${ENV_VAR} is {env!r}, which is not an executable file")
    own = _playwright_chromium()
    if own is not None:
        return str(own)
    for name in ON_PATH:
        exe = shutil.which(name)
        if exe:
            return exe
    raise BrowserNotFound(
        f"no Chromium found: set ${ENV_VAR}, or run `playwright install chromium` "
        f"(looked in {playwright_browsers_dir()}), or put one of {', '.join(ON_PATH)} on PATH "
        "(Debian: apt-get install chromium)"
    )


def check_playwright() -> None:
    """Raise BrowserNotFound when the Playwright package is missing (the `render` extra)."""
    if importlib.util.find_spec("playwright") is None:
        raise BrowserNotFound(
            "rendering needs Playwright: pip install 'hyperguider[render]' (or pip install "
            "playwright)"
        )


def render_ready() -> str:
    """Playwright importable and a Chromium found: the executable, else BrowserNotFound."""
    check_playwright()
    return find_chromium()


__all__ = [
    "ENV_VAR",
    "ON_PATH",
    "BrowserNotFound",
    "check_playwright",
    "find_chromium",
    "playwright_browsers_dir",
    "render_ready",
]
