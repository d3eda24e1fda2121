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
