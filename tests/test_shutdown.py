"""`hyperguider serve` stops cleanly on SIGTERM and on SIGINT: the edit a client made is in the
session file, the journal is gone, the command returns 0; the second start resumes the first.

The server runs in this process's main thread (signal handlers live there) and a helper
thread plays the client, then sends the signal to this process."""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time

from _kill_harness import TINY_TOML
from _ws_client import ViserWsClient, yaw_quaternion

from hyperguider.app import free_port
from hyperguider.cli import main
from hyperguider.session import read_session_file
from hyperguider.session.journal import journal_path, read_journal

TOKEN = "shutdown-test-token"


def _goal_on_disk(session, y: float) -> bool:
    """Whether the goal move is in the journal, or already in a snapshot that cleared it."""
    records = read_journal(journal_path(session)).records
    # Any record, not only the last: the learning run the commit starts (`serve` learns on
    # each edit) journals its weights right after it.
    if any(r.get("what") == "set_goal" for r in records):
        return True
    return session.exists() and abs(read_session_file(session).state.goal.position[1] - y) < 1e-9


async def _drag_goal(url: str, y: float, session) -> bool:
    deadline = time.monotonic() + 180
    while not journal_path(session).exists():  # the app opens it once it is up
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.1)
    while True:
        try:
            client = await ViserWsClient.connect(url)
            break
        except OSError:
            if time.monotonic() > deadline:
                return False
            await asyncio.sleep(0.2)
    try:
        if not await client.wait_for(lambda: "/edit/goal" in client.gizmos, 120):
            return False
        await client.drag_to("/edit/goal", (1.3, y, 0.28), yaw_quaternion(0.0))
        for _ in range(600):
            if _goal_on_disk(session, y):
                return True
            await asyncio.sleep(0.05)
        return False
    finally:
        await client.close()


def test_sigterm_and_sigint_save_and_exit_zero(tmp_path, capsys):
    (tmp_path / "tiny.toml").write_text(TINY_TOML)
    session = tmp_path / "s.hgsession"
    before = signal.getsignal(signal.SIGTERM)  # not always SIG_DFL: e.g. ray.init sets one
    # SIGINT comes twice, 20 ms apart: Ctrl-C under `timeout` or a supervisor reaches the
    # server from the terminal and again forwarded; the second must not break the shutdown.
    for sig, y, times in ((signal.SIGTERM, 0.2, 1), (signal.SIGINT, -0.2, 2)):
        port = free_port()
        edited: list[bool] = []

        def client(port=port, sig=sig, y=y, edited=edited, times=times) -> None:
            try:
                url = f"http://127.0.0.1:{port}/?token={TOKEN}"  # through the gate
                edited.append(asyncio.run(_drag_goal(url, y, session)))
            finally:
                for _ in range(times):  # acknowledged or not: stop the server
                    os.kill(os.getpid(), sig)
                    time.sleep(0.02)

        helper = threading.Thread(target=client, daemon=True)
        helper.start()
        rc = main(
            [
                "serve", "--scene", str(tmp_path / "tiny.toml"), "--robot", "solo12",
                "--port", str(port), "--xr-port", str(free_port()), "--token", TOKEN,
                "--session", str(session), "--export-dir", str(tmp_path / "out"),
            ]
        )  # fmt: skip
        helper.join(30)
        out = capsys.readouterr().out
        assert edited == [True], out
        assert rc == 0, out
        assert "stopped; the session is saved in" in out
        assert not journal_path(session).exists()
        saved = read_session_file(session)
        assert abs(saved.state.goal.position[1] - y) < 1e-9
        assert saved.journal is None
    assert len(saved.undo) >= 2  # both runs' goal moves are in the history
    assert signal.getsignal(signal.SIGTERM) == before  # handlers given back
