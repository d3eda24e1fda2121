"""`.ci/run` fails when any of its steps fails: run with stand-ins for pip, python and ruff
that log their calls and exit with the code a test chooses."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / ".ci" / "run"

STAND_IN = """#!/bin/sh
echo "$(basename "$0") $*" >> "$CI_LOG"
case "$(basename "$0") $*" in
  pip*) exit "${PIP_RC:-0}" ;;
  *pytest*) exit "${PYTEST_RC:-0}" ;;
  ruff*) exit "${RUFF_RC:-0}" ;;
esac
exit 0
"""


def _run(tmp_path: Path, **codes: int) -> tuple[int, list[str]]:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    for name in ("pip", "python", "ruff", "apt-get"):
        (bin_dir / name).write_text(STAND_IN)
        (bin_dir / name).chmod(0o755)
    log = tmp_path / "calls.log"
    log.unlink(missing_ok=True)
    env = {
        "PATH": f"{bin_dir}{os.pathsep}/usr/bin{os.pathsep}/bin",
        "CI_LOG": str(log),
        **{k: str(v) for k, v in codes.items()},
    }
    proc = subprocess.run(["bash", str(SCRIPT)], env=env, capture_output=True, timeout=60)
    calls = log.read_text().splitlines() if log.exists() else []
    return proc.returncode, calls


pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def test_all_steps_pass_and_pytest_reports_the_slowest_tests(tmp_path):
    code, calls = _run(tmp_path)
    assert code == 0
    assert calls[0] == "pip install .[test]"
    pytest_call = next(c for c in calls if "pytest" in c)
    assert pytest_call.startswith("python -P -m pytest") and "--durations=25" in pytest_call
    assert calls[-1] == "ruff check ."


def test_a_failed_install_fails_the_script_before_pytest(tmp_path):
    code, calls = _run(tmp_path, PIP_RC=1)
    assert code != 0
    assert calls == ["pip install .[test]"]


@pytest.mark.parametrize("rc", [1, 5])
def test_failing_tests_or_no_tests_fail_the_script(tmp_path, rc):
    code, calls = _run(tmp_path, PYTEST_RC=rc)
    assert code != 0 and not any(c.startswith("ruff") for c in calls)


def test_a_lint_failure_fails_the_script(tmp_path):
    code, _ = _run(tmp_path, RUFF_RC=1)
    assert code != 0
