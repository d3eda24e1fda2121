"""What a user installs: the package CI tests is the installed one, and its data is inside."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import hyperguider

CHECKOUT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(
    not os.environ.get("HYPERGUIDER_TEST_INSTALLED"),
    reason="only under .ci/run, which installs the package non-editable",
)
def test_the_tests_import_the_installed_package_not_the_checkout():
    package = Path(hyperguider.__file__).resolve().parent
    assert CHECKOUT not in package.parents, f"hyperguider imported from the checkout: {package}"


def test_builtin_scenes_ship_inside_the_package():
    from hyperguider.scene import list_scenes, load_scene

    names = [name for name, _ in list_scenes()]
    assert "stairs10" in names
    assert load_scene("stairs10").path is not None


def test_child_processes_import_the_package_the_tests_import():
    """A child started from the checkout (cwd) imports what the tests import: under .ci/run
    the installed package, not the checkout that `python -c` would put first on sys.path."""
    import subprocess

    from _proc import child_env, python

    proc = subprocess.run(
        python("-c", "import hyperguider; print(hyperguider.__file__)"),
        cwd=CHECKOUT,
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).resolve() == Path(hyperguider.__file__).resolve()


def _checkout_packages() -> set[str]:
    """Every package folder of the checkout, dotted: what a non-editable install must carry."""
    root = CHECKOUT / "hyperguider"
    return {
        ".".join(init.parent.relative_to(CHECKOUT).parts)
        for init in root.rglob("__init__.py")
        if "__pycache__" not in init.parts
    }


def test_pyproject_lists_every_package_of_the_checkout():
    """setuptools installs only the packages pyproject names: a new sub-package left out of the
    list imports from an editable checkout and fails in every non-editable install (CI's)."""
    import tomllib

    listed = set(
        tomllib.loads((CHECKOUT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    missing = _checkout_packages() - listed
    assert not missing, f"pyproject.toml [tool.setuptools] packages lacks {sorted(missing)}"


def test_every_package_imports_from_where_hyperguider_does():
    import importlib

    base = Path(hyperguider.__file__).resolve().parent
    for name in sorted(_checkout_packages()):
        module = importlib.import_module(name)
        assert base in Path(module.__file__).resolve().parents or name == "hyperguider", name
