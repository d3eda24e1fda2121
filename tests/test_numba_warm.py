"""The numba warm-up of xdist runs (tests/_numba_warm.py), and the kernel builds it relies on:
one compiled type per kernel for what the planner passes, so that one warm-up covers them."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import _numba_warm
import pytest

# After the warm-up's plans: every numba kernel of the package and its compiled types.
_SIGNATURES = """
import sys
from numba.core.registry import CPUDispatcher
found = {}
for name, module in list(sys.modules.items()):
    if name.startswith("hyperguider"):
        for key, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name:
                found[name + "." + key] = [str(s) for s in value.signatures]
print("SIGNATURES", json.dumps(found))
"""


# Known, not by design (robot/_kinematics.py, reported to its owner): stance_ik and chain_ik
# get read-only targets, leg_ik and legs_ik writable ones, so _solve_rows and _newton build twice.
_TWICE = {"_grow", "_sift_up", "_sift_down", "_solve_rows", "_newton"}


def test_the_warm_up_plan_builds_each_kernel_it_calls_for_one_type():
    """A read-only grid where another call passes a writable one, or a literal where another
    passes an int64, is a second build of the whole kernel (seconds each): the warm-up's plans,
    heading-aware search off and on, call each kernel with one type, so the tests load exactly
    what it compiled."""
    run = subprocess.run(
        [sys.executable, "-c", _numba_warm._CHILD + _SIGNATURES, json.dumps(sys.path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    line = next(x for x in run.stdout.splitlines() if x.startswith("SIGNATURES "))
    found = json.loads(line.removeprefix("SIGNATURES "))
    called = {k: v for k, v in found.items() if v}
    assert "hyperguider.planning._astar_kernel.astar_search" in called
    assert "hyperguider.planning._heading_kernel.search" in called
    assert "hyperguider.robot._kinematics.leg_ik" in called
    # Built twice by design: _grow for the float64 and the int64 arrays of both searches;
    # the heap's sifts for the grid search's int64 heap base and the heading search's literal 0.
    twice = {k: v for k, v in called.items() if len(v) > 1 and k.rsplit(".", 1)[1] not in _TWICE}
    assert not twice, twice


def test_a_worker_waits_for_the_warm_up_child_to_end(monkeypatch):
    child = subprocess.Popen([sys.executable, "-c", "input()"], stdin=subprocess.PIPE)
    monkeypatch.setenv(_numba_warm.ENV, str(child.pid))
    try:
        assert not _numba_warm.wait(polls=3, every=0.01)  # still running: it gives up
        child.communicate(b"\n")  # ended (and reaped)
        assert _numba_warm.wait(polls=3, every=0.01)
    finally:
        child.kill()
        child.wait()


def test_a_worker_of_a_session_without_warm_up_does_not_wait(monkeypatch):
    monkeypatch.delenv(_numba_warm.ENV, raising=False)
    assert _numba_warm.wait(polls=0)


def test_the_verdict_names_a_failed_warm_up(tmp_path):
    log = tmp_path / "log"
    log.write_text("Traceback ...\nImportError: no module named hyperguider\n")
    child = subprocess.Popen([sys.executable, "-c", "raise SystemExit(3)"])
    child.wait()
    line = _numba_warm.verdict(child, log)
    assert "exit code 3" in line and "ImportError" in line
    assert not log.exists()
    log.write_text("")
    ok = subprocess.Popen([sys.executable, "-c", "pass"])
    ok.wait()
    assert _numba_warm.verdict(ok, log) == ""


@pytest.mark.parametrize(
    ("workers", "args", "starts"),
    [
        (2, ["tests"], True),  # CI: -n auto on the whole suite (pyproject's testpaths)
        (2, ["."], True),
        (0, ["tests"], False),  # one process compiles each kernel once anyway
        (1, ["tests"], False),
        (2, ["tests/test_fuzz.py"], False),  # a few files: the warm-up would cost more
    ],
)
def test_the_controller_warms_up_for_two_or_more_workers_on_the_whole_suite(
    monkeypatch, workers, args, starts
):
    import _mypy_run
    import conftest

    monkeypatch.setattr(conftest, "_MYPY", {})  # this session's own runs stay untouched
    monkeypatch.setattr(conftest, "_WARM", {})
    monkeypatch.setattr(_mypy_run, "start", lambda: None)
    calls = []
    monkeypatch.setattr(_numba_warm, "start", lambda: calls.append(1))
    root = Path(conftest.__file__).resolve().parents[1]
    config = SimpleNamespace(
        option=SimpleNamespace(numprocesses=workers),
        args=args,
        invocation_params=SimpleNamespace(dir=root),
    )
    conftest.pytest_configure(config)
    assert bool(calls) == starts
