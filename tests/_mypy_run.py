"""mypy on the package, started once when the session starts so that its cold run (~45 s of one
core on CI, where no .mypy_cache exists) overlaps the other tests instead of holding up the
worker that reaches tests/test_types.py. The test collects the verdict; where no run was
started (the test run alone through a path conftest did not expect), it runs mypy itself.

The result lands in a folder named by $HYPERGUIDER_MYPY_RUN, which xdist's workers inherit:
`out` (mypy's stdout and stderr) is written first, then `rc`, renamed into place, so that a
reader that sees `rc` sees the whole output."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = "HYPERGUIDER_MYPY_RUN"
# Run by the background child: argv[1] the result folder, argv[2] mypy's folder, then mypy's
# arguments. mypy runs in this process (mypy.api, as `python -m mypy` does), so that killing
# the child stops mypy too.
_CHILD = """
import os, sys
from pathlib import Path
from mypy import api
out = Path(sys.argv[1])
os.chdir(sys.argv[2])
stdout, stderr, rc = api.run(sys.argv[3:])
(out / "out").write_text(stdout + stderr)
(out / "rc.tmp").write_text(str(rc))
os.replace(out / "rc.tmp", out / "rc")
"""
ARGS = ["--config-file", str(ROOT / "pyproject.toml")]
COMMAND = [sys.executable, "-m", "mypy", *ARGS]


def start() -> subprocess.Popen | None:
    """Start mypy in the background and name its result folder in $HYPERGUIDER_MYPY_RUN; None
    where mypy is not installed."""
    try:
        import mypy  # noqa: F401
    except ImportError:
        return None
    folder = tempfile.mkdtemp(prefix="hyperguider-mypy-")
    os.environ[ENV] = folder
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, folder, str(ROOT), *ARGS],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    (Path(folder) / "pid").write_text(str(child.pid))
    return child


def verdict(timeout: float) -> tuple[int, str]:
    """mypy's exit code and output: the background run's, waited for up to `timeout` seconds
    (a count of polls, so a late run fails the test instead of hanging it), or a run of its own
    where none was started."""
    folder = os.environ.get(ENV)
    if not folder or not Path(folder).is_dir():
        run = subprocess.run(COMMAND, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
        return run.returncode, run.stdout + run.stderr
    rc = Path(folder) / "rc"
    pid = int((Path(folder) / "pid").read_text())
    for _ in range(int(timeout / 0.2)):
        if rc.exists():
            return int(rc.read_text()), (Path(folder) / "out").read_text()
        if not _alive(pid) and not rc.exists():
            raise RuntimeError(f"the background mypy run (pid {pid}) ended without a verdict")
        time.sleep(0.2)
    raise TimeoutError(f"the background mypy run ({folder}) gave no verdict in {timeout:.0f} s")


def _alive(pid: int) -> bool:
    """Whether process `pid` still runs (a zombie, ended but not yet reaped, counts as ended)."""
    if not Path("/proc/self").is_dir():  # no /proc to ask (macOS): signal 0 tells
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
