"""The kill harness: a session served in a child process takes a stream of edits, acknowledges
each one after the session accepted it (what the app draws on `EditApplied`), and is killed
with SIGKILL at a random moment; the next child resumes from the session file and its
journal and reports what it holds, which must be the state after *every* acknowledged edit
(and maybe after some sent but not yet acknowledged ones), undo and redo stacks included.
Used by tests/test_journal.py (a few kills) and benchmarks/soak_kill.py (>= 50).

Children are forked from a warm "zygote" process (imports done, robot loaded, kernels
compiled), so a round costs the session's construction, not Python's start-up. Optionally a
torn journal tail (a record cut short, or garbage) is appended after a kill, as a power cut
in the middle of an append would leave it; the resume must drop it and lose nothing acked.
"""

from __future__ import annotations

import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

TINY_TOML = """\
[scene]
name = "tiny"
description = "tiny kill-test scene"
voxel_size = 0.05
robot = "solo12"
ground = { min = [-0.8, -0.8], max = [1.8, 0.8], terrain = "concrete" }
start = { position = [-0.4, 0.0, 0.28], yaw_deg = 0.0 }
goal = { position = [1.4, 0.0, 0.28], yaw_deg = 0.0 }

[[box]]
name = "step"
center = [0.5, 0.55, 0.05]
size = [0.4, 0.5, 0.1]
terrain = "wood"
"""


# ====================================================================== the edit stream
def scripted_edit(session, k: int, seed: int) -> None:
    """Edit number `k` of the stream: chosen from `k`, `seed` and the current state only, so
    the driver's reference session and the child make the same edit."""
    rng = random.Random(seed * 1_000_003 + k)
    ids = [oid for oid, _ in session.state.obstacles]
    r = rng.random()
    xy = (rng.uniform(-0.6, 1.6), rng.uniform(-0.6, 0.6))
    if r < 0.3 or not ids:
        session.add_obstacle((*xy, 0.5), (0.1, 0.12, 0.1), rng.uniform(-1, 1))
    elif r < 0.5:
        session.move_obstacle(rng.choice(ids), (*xy, 0.5), rng.uniform(-1, 1))
    elif r < 0.6:
        session.resize_obstacle(rng.choice(ids), (rng.uniform(0.05, 0.3),) * 3)
    elif r < 0.68:
        session.remove_obstacle(rng.choice(ids))
    elif r < 0.8:
        session.set_goal((rng.uniform(1.0, 1.5), rng.uniform(-0.4, 0.4), 0.28), rng.uniform(-3, 3))
    elif r < 0.9:
        session.undo()
    else:
        session.redo()


def state_doc(session) -> dict:
    """The edit state and both history stacks as JSON (what is compared)."""
    from hyperguider.session.delta import chain
    from hyperguider.session.fileformat import _state_to_json

    snap = session.snapshot()
    return {
        "state": _state_to_json(snap.state),
        "undo": chain(snap.undo, snap.state),
        "redo": chain(snap.redo, snap.state),
    }


# ====================================================================== the child side
def _child(work: Path, plan: bool) -> None:
    """In a forked child: resume or start the session, report it, then serve edits."""
    from hyperguider.session import Session, load_session

    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.connect(str(work / "driver.sock"))
    f = sock.makefile("rwb", buffering=0)
    path = work / "kill.hgsession"
    hello = json.loads(f.readline())
    if path.exists():
        session = load_session(path, autoplan=plan)
    else:
        session = Session(str(work / "tiny.toml"), autoplan=plan)
    saver = session.autosave(path, journal=True)
    f.write((json.dumps({"ready": state_doc(session), "pid": os.getpid()}) + "\n").encode())
    seed = int(hello["seed"])
    for line in f:
        k = int(line)
        scripted_edit(session, k, seed)
        f.write(f"{k}\n".encode())
    saver.close()
    os._exit(0)


def zygote(work: Path, plan: bool) -> None:
    """Warm up, then fork one child per line read from stdin (prints its pid)."""
    from hyperguider.session import Session

    Session(str(work / "tiny.toml"), autoplan=False).close()  # imports, robot, kernels
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # children are reaped by the kernel
    print("warm", flush=True)
    for _ in sys.stdin:
        pid = os.fork()
        if pid == 0:
            try:
                _child(work, plan)
            finally:
                os._exit(1)
        print(pid, flush=True)


# ====================================================================== the driver
@dataclass
class KillReport:
    kills: int = 0
    acked: int = 0
    """Edits acknowledged over all rounds."""
    sent: int = 0
    lost: int = 0
    """Acknowledged edits missing after a resume (must be 0)."""
    unacked_kept: int = 0
    """Edits sent but not yet acknowledged at the kill that the resume still held."""
    torn_injected: int = 0
    torn_recovered: int = 0
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def summary(self) -> str:
        return (
            f"{self.kills} SIGKILLs, {self.acked} edits acknowledged, {self.lost} lost, "
            f"{self.unacked_kept} unacknowledged kept, torn tails {self.torn_recovered}/"
            f"{self.torn_injected} recovered, {self.seconds:.0f} s"
        )


def run_kills(
    n: int,
    work: Path,
    *,
    seed: int = 1,
    plan: bool = False,
    window: tuple[float, float] = (0.05, 0.6),
    torn_every: int = 3,
) -> KillReport:
    """`n` rounds of: fork a child, stream edits, SIGKILL it at a random time in `window`
    seconds; then a last child only resumes. Each resume is compared with the reference."""
    from _proc import Lines, popen

    from hyperguider.session import Session
    from hyperguider.session.journal import frame, journal_path

    work.mkdir(parents=True, exist_ok=True)
    (work / "tiny.toml").write_text(TINY_TOML)
    rng = random.Random(seed)
    report = KillReport()
    t0 = time.monotonic()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(str(work / "driver.sock"))
    listener.listen(4)
    listener.settimeout(120)
    # -P and the tests' own hyperguider on PYTHONPATH (tests/_proc.py): the zygote imports
    # the package the tests import, not whatever the script's folder offers.
    zyg = popen(
        [__file__, "--zygote", str(work), *(["--plan"] if plan else [])], stdin=subprocess.PIPE
    )
    zyg_out = Lines(zyg.stdout)
    ref = Session(str(work / "tiny.toml"), autoplan=False)
    try:
        if zyg_out.next(120) != "warm":
            raise RuntimeError("the zygote did not start")
        expected = [state_doc(ref)]  # expected[k]: after edits 1..k
        done = last_acked = last_sent = 0  # edits the last resume held; acked; sent
        torn_pending = False
        for round_no in range(n + 1):
            zyg.stdin.write("go\n")
            zyg.stdin.flush()
            pid = int(zyg_out.next(30))
            conn, _ = listener.accept()
            conn.settimeout(60)  # a child that never says it is ready fails the round
            f = conn.makefile("rwb", buffering=0)
            f.write((json.dumps({"seed": seed}) + "\n").encode())
            ready = json.loads(f.readline())["ready"]
            held = [k for k in range(last_acked, last_sent + 1) if expected[k] == ready]
            if not held:
                report.lost += max(1, last_acked - done)
                report.failures.append(
                    f"round {round_no}: the resumed state matches no edit in "
                    f"{last_acked}..{last_sent}"
                )
                os.kill(pid, signal.SIGKILL)
                break
            report.unacked_kept += max(held) - last_acked
            report.torn_recovered += torn_pending
            done = last_sent = last_acked = max(held)
            if round_no == n:
                os.kill(pid, signal.SIGKILL)
                break
            del expected[done + 1 :]
            _sync_reference(ref, expected, done)  # continue from what was kept
            deadline = time.monotonic() + rng.uniform(*window)
            conn.setblocking(False)
            buf = b""
            while time.monotonic() < deadline:
                if last_sent - last_acked < 4:
                    k = last_sent + 1
                    scripted_edit(ref, k, seed)
                    expected.append(state_doc(ref))
                    conn.sendall(f"{k}\n".encode())
                    last_sent = k
                    report.sent += 1
                if select.select([conn], [], [], 0.002)[0]:
                    try:
                        buf += conn.recv(65536)
                    except BlockingIOError:
                        pass
                    *lines, buf = buf.split(b"\n")
                    for line in lines:
                        last_acked = max(last_acked, int(line))
            os.kill(pid, signal.SIGKILL)
            report.kills += 1
            report.acked += last_acked - done
            _wait_gone(pid)
            conn.close()
            torn_pending = False
            jp = journal_path(work / "kill.hgsession")
            if torn_every and report.kills % torn_every == 0 and jp.exists():
                whole = frame({"seq": 10**9, "op": "edit", "what": "torn", "delta": {}})
                cut = rng.random() < 0.5
                tail = whole[: rng.randrange(1, len(whole))] if cut else os.urandom(40)
                with open(jp, "ab") as jf:
                    jf.write(tail)
                report.torn_injected += 1
                torn_pending = True
    finally:
        ref.close()
        zyg.stdin.close()
        zyg.wait(timeout=30)
        listener.close()
    report.seconds = time.monotonic() - t0
    return report


def _sync_reference(ref, expected: list[dict], done: int) -> None:
    """Make `ref` hold expected[done] again (it may have run ahead of what was kept)."""
    if state_doc(ref) == expected[done]:
        return
    from hyperguider.session.delta import unchain
    from hyperguider.session.reader import _Reader

    doc = expected[done]
    state = _Reader("reference").state(doc["state"])
    undo = unchain(doc["undo"], state, where="undo")
    redo = unchain(doc["redo"], state, where="redo")
    ref.edits.resume(undo, state, redo)


def _wait_gone(pid: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.005)


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--zygote":
        zygote(Path(sys.argv[2]), "--plan" in sys.argv)
