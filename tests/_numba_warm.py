"""numba's kernels compiled once per session, while xdist's workers collect.

Cold (a fresh clone on CI: no `__pycache__/*.nbi`), every process compiles each kernel it calls
the first time: with `-n 2`, both workers compiled the A*, voxel, standable and leg IK kernels
(~27 s of one core each), and the heading kernels too where HEADING_AWARE is on (~22 s more).
numba writes each compiled kernel to the package's cache, so compiling them once in one
process leaves the workers only the cache to load.

conftest calls `start()` in xdist's controller, next to the background mypy run, and each
worker calls `wait()` once it has collected (~13 s of one core each, which overlaps the
warm-up), before its first test: a worker's first numba call comes after the warm-up ended.
The child runs one short plan through the public API with the heading-aware search off and
on, so it compiles the very kernel types the tests call. A kernel it misses, or a failed
warm-up, costs time only: the workers then compile it themselves.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _mypy_run import _alive

ENV = "HYPERGUIDER_NUMBA_WARM"
"""The warm-up child's pid, which xdist's workers inherit."""

# Run by the child: argv[1] the controller's sys.path (as JSON; xdist's workers get the same),
# so that it imports, and fills the cache of, the same hyperguider the workers import.
_CHILD = """
import json, sys
sys.path[:] = json.loads(sys.argv[1])
import hyperguider.planning.world as world
from hyperguider.planning import LocalPlannerParams
from hyperguider.session import Session

for heading in (False, True):
    world.HEADING_AWARE = heading
    with Session("stairs10", "go1", autoplan=False, params=LocalPlannerParams(max_states=40)) as s:
        s.iterate()
"""


def start() -> tuple[subprocess.Popen, Path] | None:
    """Start the warm-up child and name its pid in $HYPERGUIDER_NUMBA_WARM; returns it and the
    file its output goes to. None without /proc, where a worker could not tell the ended
    child (a zombie until the controller reaps it) from a running one."""
    if not Path("/proc/self").is_dir():
        return None
    fd, log = tempfile.mkstemp(prefix="hyperguider-numba-warm-", suffix=".log")
    with os.fdopen(fd, "w") as out:
        child = subprocess.Popen(
            [sys.executable, "-c", _CHILD, json.dumps(sys.path)],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    os.environ[ENV] = str(child.pid)
    return child, Path(log)


def wait(polls: int = 1500, every: float = 0.2) -> bool:
    """In a worker: wait until the warm-up child named in $HYPERGUIDER_NUMBA_WARM has ended, for
    at most `polls` looks (a hung warm-up then costs its gain, not the run); whether it had."""
    pid = os.environ.get(ENV)
    if not pid:
        return True
    for _ in range(polls):
        if not _alive(int(pid)):
            return True
        time.sleep(every)
    return False


def verdict(child: subprocess.Popen, log: Path) -> str:
    """In the controller at the end: '' when the warm-up ran through, else a line saying what
    went wrong (a warm-up still running is stopped); its log is removed."""
    rc = child.poll()
    if rc is None:
        child.kill()
        child.wait()
    tail = log.read_text(errors="replace")[-300:].strip().replace("\n", " | ")
    log.unlink(missing_ok=True)
    if rc == 0:
        return ""
    what = "still running at the end" if rc is None else f"exit code {rc}"
    return f"numba warm-up ({what}); the workers compiled what it did not: {tail}"
