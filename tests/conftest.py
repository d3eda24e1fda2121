"""Fixtures shared by test files."""

from __future__ import annotations

import os
import shutil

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


_MYPY: dict = {}
_WARM: dict = {}


def _reaches(config, *files: str) -> bool:
    """Whether this session's arguments reach the whole tests folder (no paths: pyproject's
    testpaths; the tests folder; the checkout) or one of `files` in it."""
    start = str(config.invocation_params.dir)
    args = [os.path.abspath(os.path.join(start, a.split("::")[0])) for a in config.args]
    here = os.path.dirname(os.path.abspath(__file__))
    whole = (here, os.path.dirname(here), *(os.path.join(here, f) for f in files))
    return any(a in whole for a in args)


def pytest_configure(config):
    """In xdist's controller or the only process: hand files out in this file's order, start
    mypy in the background (tests/_mypy_run.py) where tests/test_types.py will run, and
    compile numba's kernels once (tests/_numba_warm.py) where two or more workers run the
    whole suite."""
    if hasattr(config, "workerinput"):
        return
    # xdist (3.6+) hands out --dist loadfile's files by their number of tests, most first,
    # unless told not to; keep the order pytest_collection_modifyitems below gives instead.
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False
    if not _reaches(config, "test_types.py"):
        return
    from _mypy_run import start

    _MYPY["child"] = start()
    if (getattr(config.option, "numprocesses", None) or 0) >= 2 and _reaches(config):
        import _numba_warm

        _WARM["child"] = _numba_warm.start()


def pytest_collection_finish(session):
    """In an xdist worker: wait for the numba warm-up to end before the first test, so that the
    kernels are loaded from its cache, not compiled a second time here."""
    if hasattr(session.config, "workerinput"):
        import _numba_warm

        _numba_warm.wait()


def pytest_terminal_summary(terminalreporter):
    """Say so where the numba warm-up failed (it costs time only, never a test)."""
    started = _WARM.pop("child", None)
    if started:
        import _numba_warm

        line = _numba_warm.verdict(*started)
        if line:
            terminalreporter.write_line(line)


def pytest_unconfigure(config):
    """Stop a mypy run nobody waited for and remove its result folder."""
    started = _WARM.pop("child", None)
    if started:
        import _numba_warm

        _numba_warm.verdict(*started)
    child = _MYPY.pop("child", None)
    if child is None:
        return
    if child.poll() is None:
        child.kill()
        child.wait()
    from _mypy_run import ENV

    folder = os.environ.pop(ENV, "")
    if folder:
        shutil.rmtree(folder, ignore_errors=True)


# The test files that take longest (seconds per file, summed from a --durations=0 run on a quiet
# machine, 2026-12-18). With `--dist loadfile` each file runs whole on one worker, and xdist
# hands files out in collection order; tests/test_xr_*.py sort last, so a long file handed out
# at the end ran while the other worker sat idle. Handing out the long files first (the longest
# processing time rule) lets the short ones fill both workers at the end. A file not listed
# keeps its place after these; a stale number only costs balance, never a test.
_HEAVY = {
    "test_browser_edits.py": 79,
    "test_experiments.py": 60,
    "test_browser.py": 56,
    "test_xr_browser.py": 56,
    "test_plans_walkable.py": 45,
    "test_load.py": 31,
    "test_heading_astar.py": 30,  # numba compiles the heading kernels on first use
    "test_indoor_scenes.py": 25,
    "test_fuzz.py": 24,  # 46 before the 2000-box fill and whole plans per example went (CPU x0.52)
    "test_app.py": 24,
    "test_scene.py": 22,
    "test_export.py": 20,
    "test_browser_tools.py": 19,
    "test_reproducible.py": 18,
    "test_serve_url.py": 17,
    "test_foxglove_live.py": 17,
    # Last: it collects the verdict of the mypy run started with the session (tests/_mypy_run.py),
    # which by then has had the whole session to finish.
    "test_types.py": -1,
}


def pytest_collection_modifyitems(session, config, items):
    """Longest files first, tests/test_types.py last (see _HEAVY); within a file the order
    stays as written."""
    items.sort(key=lambda item: -_HEAVY.get(item.path.name, 0))
