"""Child Python processes for the tests: they import the same `hyperguider` as the tests, and
every read of their output has a deadline.

`python -m` and `python -c` put the current folder first on `sys.path`, so a child started
from the checkout would import the checkout even where the tests import the installed package
(`.ci/run` sets HYPERGUIDER_TEST_INSTALLED=1 and runs pytest with -P). Children run with -P
too; where the tests import a checkout instead (pytest run from a worktree without -P), that
checkout goes on the child's PYTHONPATH, so the child tests the same code.
"""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import hyperguider


def python(*args: str) -> list[str]:
    """argv for a child Python that does not put its folder or script's folder on sys.path."""
    return [sys.executable, "-P", *args]


def child_env(base: dict | None = None, **extra: str) -> dict[str, str]:
    """The environment for a child: `base` (default: this process's), plus the folder this
    process imports hyperguider from when that is not the installed package."""
    env = dict(os.environ if base is None else base, **extra)
    if not os.environ.get("HYPERGUIDER_TEST_INSTALLED"):
        root = str(Path(hyperguider.__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def popen(argv: Sequence[str], **kwargs) -> subprocess.Popen:
    """Popen a child Python (argv without the interpreter) with text stdout piped."""
    kwargs.setdefault("env", child_env())
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("text", True)
    return subprocess.Popen(python(*argv), **kwargs)


class Lines:
    """A child's output stream read line by line on a thread, so that every wait for a line
    has a deadline (a bare readline() blocks forever on a child that hangs silently)."""

    def __init__(self, stream) -> None:
        self._queue: queue.Queue = queue.Queue()
        self.seen: list[str] = []
        self._eof = False
        threading.Thread(target=self._pump, args=(stream,), daemon=True).start()

    def _pump(self, stream) -> None:
        try:
            for line in stream:
                self._queue.put(line)
        finally:
            self._queue.put(None)

    def next(self, timeout: float) -> str:
        """The next line (without its newline); '' at end of stream; TimeoutError after
        `timeout` seconds."""
        if self._eof:
            return ""
        try:
            line = self._queue.get(timeout=timeout)
        except queue.Empty:
            raise TimeoutError(
                f"no line from the child within {timeout} s; it printed: {self.seen[-20:]}"
            ) from None
        if line is None:
            self._eof = True
            return ""
        line = line.rstrip("\n")
        self.seen.append(line)
        return line

    def until(self, done: Callable[[str], bool], timeout: float) -> str:
        """Read until a line satisfies `done` and return it; AssertionError when the stream
        ends or `timeout` seconds pass first."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no such line within {timeout} s: {self.seen[-20:]}")
            line = self.next(left)
            if self._eof:
                raise AssertionError(f"the child's output ended first: {self.seen[-20:]}")
            if done(line):
                return line

    def rest(self, timeout: float) -> str:
        """Everything up to the end of the stream (the child exits), within `timeout` s."""
        deadline = time.monotonic() + timeout
        start = len(self.seen)
        while not self._eof:
            self.next(max(0.0, deadline - time.monotonic()))
        return "\n".join(self.seen[start:])


def stop(proc: subprocess.Popen, sig: int | None = None, timeout: float = 30.0) -> int:
    """Send `sig` (if any), wait up to `timeout` s, then kill; the exit code."""
    if sig is not None and proc.poll() is None:
        proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(10)
