"""The package passes mypy at the level pyproject.toml's [tool.mypy] sets (every module checked;
a few keep named error codes off until fixed), so a typed contract broken anywhere fails CI."""

from __future__ import annotations

import pytest
from _mypy_run import verdict


@pytest.mark.slow
@pytest.mark.timeout(900)  # a cold run checks ~150 modules; warm runs reuse .mypy_cache
def test_the_package_type_checks():
    pytest.importorskip("mypy")
    # conftest.py started mypy when the session began (tests/_mypy_run.py): collect its verdict.
    rc, out = verdict(timeout=840)
    assert rc == 0, f"mypy found type errors:\n{out[-8000:]}"
