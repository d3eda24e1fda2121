"""The README's first command prints a URL that opens the app in one click: `hyperguider
serve` on loopback prints the gate's URL with the token inside, a browser loads it, gets the
HttpOnly cookie, and the page's own websocket (which carries no query string) connects
through the gate with it: the panel arrives. The same URL without the token gets a 403."""

from __future__ import annotations

import queue
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import pytest
from _kill_harness import TINY_TOML

from hyperguider.app import free_port

pytestmark = pytest.mark.browser


def _lines(proc: subprocess.Popen) -> queue.Queue:
    """The child's output, line by line, read on a thread (so every wait has a deadline)."""
    q: queue.Queue = queue.Queue()

    def read() -> None:
        for line in proc.stdout:
            q.put(line.rstrip("\n"))
        q.put(None)

    threading.Thread(target=read, daemon=True).start()
    return q


def _wait_line(q: queue.Queue, prefix: str, seen: list[str], timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            line = q.get(timeout=max(0.1, deadline - time.monotonic()))
        except queue.Empty:
            break
        if line is None:
            break
        seen.append(line)
        if line.startswith(prefix):
            return line
    raise AssertionError(f"no line starting {prefix!r} within {timeout} s:\n" + "\n".join(seen))


@pytest.mark.timeout(600)
def test_the_printed_url_opens_the_app_in_one_click(browser, tmp_path):
    (tmp_path / "tiny.toml").write_text(TINY_TOML)
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "hyperguider.cli", "serve",
            "--scene", str(tmp_path / "tiny.toml"), "--port", str(port),
            "--xr-port", str(free_port()), "--export-dir", str(tmp_path / "out"),
            "--session", str(tmp_path / "s.hgsession"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip
    seen: list[str] = []
    try:
        q = _lines(proc)
        # serve imports the package, loads the robot and plans before it prints the URL: over
        # 180 s at load 14 on two cores (CI's run of 2026-12-18), hence a deadline, not a goal.
        line = _wait_line(q, "HyperGuider: ", seen, 400)
        url = line.rsplit(" at ", 1)[1]
        assert url.startswith(f"http://127.0.0.1:{port}/?token=") and len(url) > 40, line
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(url.split("?")[0], timeout=30)
        assert refused.value.code == 403
        page = browser.new_page(viewport={"width": 1000, "height": 700})
        try:
            page.goto(url)
            # The panel comes over the websocket: its button exists only once the gate let
            # the page's socket in on the cookie alone (it may sit in a folded section).
            button = page.get_by_text("Load scene / robot / voxel size")
            button.first.wait_for(state="attached", timeout=180_000)
            cookies = page.context.cookies()
            assert [c["httpOnly"] for c in cookies if c["name"] == f"hyperguider_token_{port}"]
            assert all(c["httpOnly"] for c in cookies if c["name"].startswith("hyperguider"))
        finally:
            page.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
