"""The package passes mypy at the level pyproject.toml's [tool.mypy] sets (every module checked;
a few keep named error codes off until fixed), so a typed contract broken anywhere fails CI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.timeout(900)  # a cold run checks ~150 modules; warm runs reuse .mypy_cache
def test_the_package_type_checks():
    pytest.importorskip("mypy")
    run = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=840,
    )
    assert run.returncode == 0, f"mypy found type errors:\n{run.stdout[-6000:]}{run.stderr[-2000:]}"
