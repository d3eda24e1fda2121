"""The shipped XR bundle (hyperguider/xr/static) is what web/ builds from its lockfile: a clean
`npm ci` and build in a temporary copy of web/ must give the same bytes."""

from __future__ import annotations

import filecmp
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from hyperguider.xr import static_dir

WEB = Path(__file__).resolve().parents[1] / "web"
SOURCES = ["package.json", "package-lock.json", "build.mjs", "index.html", "style.css", "src"]


def _tool(name: str) -> str:
    exe = shutil.which(name)
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail(f"{name} is needed to rebuild the XR bundle")
        pytest.skip(f"no {name}")
    return exe


@pytest.mark.timeout(900)  # npm ci (up to 600 s) and the build (up to 300 s), bounded below
def test_shipped_bundle_matches_a_clean_build_from_the_lockfile(tmp_path):
    npm, node = _tool("npm"), _tool("node")
    work = tmp_path / "web"
    work.mkdir()
    for name in SOURCES:
        src = WEB / name
        if src.is_dir():
            shutil.copytree(src, work / name)
        else:
            shutil.copy2(src, work / name)
    subprocess.run(
        [npm, "ci", "--no-audit", "--no-fund", "--loglevel=error"],
        cwd=work,
        check=True,
        timeout=600,
    )
    out = tmp_path / "out"
    subprocess.run([node, "build.mjs", "--outdir", str(out)], cwd=work, check=True, timeout=300)
    shipped = static_dir()
    built = sorted(p.name for p in out.iterdir())
    assert built == sorted(p.name for p in shipped.iterdir() if p.is_file())
    stale = [n for n in built if not filecmp.cmp(out / n, shipped / n, shallow=False)]
    assert not stale, (
        f"hyperguider/xr/static is stale ({', '.join(stale)}): run `cd web && npm ci && npm run "
        "build` and commit the result"
    )


def test_the_bundle_needs_nothing_from_a_cdn():
    text = (static_dir() / "index.html").read_text() + (static_dir() / "hgxr.js").read_text()
    assert '<script src="hgxr.js">' in text
    assert "metaQuest3" not in text  # the emulator is for tests only
    for cdn in ("unpkg.com", "jsdelivr", "cdnjs", "esm.sh", "https://cdn"):
        assert cdn not in text
