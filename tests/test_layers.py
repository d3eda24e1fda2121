"""The layering is checked, not only drawn: `lint-imports` holds the package to the contracts
in pyproject.toml's [tool.importlinter] (the core imports no session, front end or CLI; `app`
and `xr` are peers; `view` and `access` import no front end; nothing imports `cli` or `serve`;
the Session's components never import the Session facade).

It reads the source tree, so it runs on this checkout (not the installed package), and a copy
with one forbidden import shows that the check can fail."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _lint(root: Path) -> subprocess.CompletedProcess:
    pytest.importorskip("importlinter")
    # lint-imports puts its working folder first on sys.path: the tree under `root` is read.
    code = "import sys; from importlinter import cli; sys.exit(cli.lint_imports_command())"
    return subprocess.run(
        [sys.executable, "-c", code, "--no-cache"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=240,
    )


def test_the_import_contracts_hold():
    run = _lint(ROOT)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout and "BROKEN" not in run.stdout


def test_a_forbidden_import_breaks_them(tmp_path):
    shutil.copytree(
        ROOT / "hyperguider", tmp_path / "hyperguider", ignore=shutil.ignore_patterns("static")
    )
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    payloads = tmp_path / "hyperguider" / "xr" / "payloads.py"
    payloads.write_text(payloads.read_text() + "\nfrom ..app import _path_layer  # noqa\n")
    planner = tmp_path / "hyperguider" / "planning" / "guide.py"
    planner.write_text(planner.read_text() + "\nimport hyperguider.serve  # noqa\n")
    editlog = tmp_path / "hyperguider" / "session" / "durable.py"
    editlog.write_text(editlog.read_text() + "\nfrom .core import Session  # noqa\n")
    run = _lint(tmp_path)
    assert run.returncode != 0
    assert "Session components never import the Session facade (core) BROKEN" in run.stdout
    assert "hyperguider.session.durable -> hyperguider.session.core" in run.stdout
    assert "app and xr never import each other BROKEN" in run.stdout
    assert "hyperguider.xr.payloads -> hyperguider.app._path_layer" in run.stdout
    assert "hyperguider.planning.guide -> hyperguider.serve" in run.stdout
