"""The README's Python example runs as printed: it is read out of README.md, so the test
breaks when the README and the API drift apart."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_python_blocks() -> list[str]:
    """Every ```python block of the README, in order."""
    return re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.M | re.S)


def test_the_readmes_python_example_runs_and_writes_what_it_says(tmp_path, monkeypatch, capsys):
    (example,) = readme_python_blocks()  # one example; a second one needs a test too
    monkeypatch.chdir(tmp_path)  # it writes work.hgsession and run.mcap into the cwd
    exec(compile(example, str(README), "exec"), {"__name__": "readme_example"})
    out = capsys.readouterr().out
    assert "iter" in out and "requests" in out  # result.table() was printed
    assert (tmp_path / "work.hgsession").stat().st_size > 0
    assert (tmp_path / "run.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    # What Session.load("work.hgsession") resumes (read without building the maps again):
    # the box the example added.
    from hyperguider.session import read_session_file

    ((_, box),) = read_session_file(tmp_path / "work.hgsession").state.obstacles
    assert np.allclose(box.center, (1.0, 0.3, 0.45)) and np.allclose(box.size, 0.3)
