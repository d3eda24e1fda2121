"""Fixtures shared by test files."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium (Playwright) for one test file; skipped where none can be found,
    except under CI, where a missing browser is a failure (.ci/run installs one)."""
    from hyperguider.app._export import CHROMIUM_ARGS
    from hyperguider.browser import BrowserNotFound, render_ready

    try:
        exe = render_ready()
    except BrowserNotFound as exc:
        if os.environ.get("CI"):
            pytest.fail(str(exc))
        pytest.skip(str(exc))
    from playwright import sync_api

    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        yield b
        b.close()
