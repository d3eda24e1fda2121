"""The edit journal: acknowledged edits survive a kill, torn tails are dropped, undo history
comes back, and an edit the disk refuses is refused rather than shown."""

from __future__ import annotations

import random
import shutil
from pathlib import Path

import pytest
from _kill_harness import run_kills, scripted_edit

from hyperguider.errors import SessionError
from hyperguider.session import Session, load_session, read_session_file
from hyperguider.session.delta import apply_delta, delta
from hyperguider.session.journal import frame, journal_path, read_journal
from hyperguider.session.persist import replay_journal


@pytest.fixture(scope="module")
def tiny_toml(tmp_path_factory) -> Path:
    from _kill_harness import TINY_TOML

    path = tmp_path_factory.mktemp("scene") / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


def _crash_copy(folder: Path, name: str, dest: Path) -> Path:
    """The files as a SIGKILL would leave them (nothing closed or flushed)."""
    dest.mkdir()
    for p in folder.glob(name + "*"):
        shutil.copy(p, dest / p.name)
    return dest / name


def test_delta_turns_any_state_into_any_other(tiny_toml):
    with Session(str(tiny_toml), autoplan=False) as s:
        states = [s.state]
        for k in range(1, 120):
            scripted_edit(s, k, seed=7)
            states.append(s.state)
    rng = random.Random(3)
    for _ in range(300):
        a, b = rng.choice(states), rng.choice(states)
        assert apply_delta(a, delta(a, b)) == b
    with pytest.raises(SessionError, match="order"):
        apply_delta(states[-1], {"order": [12345]})


def test_journal_tail_torn_at_any_byte_is_dropped(tmp_path):
    from hyperguider.session.journal import Journal

    j = Journal(tmp_path / "j.journal")
    for i in range(3):
        j.append({"op": "edit", "what": f"e{i}", "delta": {"next_id": i + 2}})
    j.close()
    clean = (tmp_path / "j.journal").read_bytes()
    assert [r["seq"] for r in read_journal(tmp_path / "j.journal").records] == [1, 2, 3]
    last = frame({"seq": 4, "op": "edit", "what": "e3", "delta": {}})
    for cut in range(1, len(last)):
        (tmp_path / "j.journal").write_bytes(clean + last[:cut])
        got = read_journal(tmp_path / "j.journal")
        assert [r["seq"] for r in got.records] == [1, 2, 3] and got.torn_bytes == cut
    flipped = bytearray(clean + last)
    flipped[-3] ^= 0x20  # a damaged payload: the checksum catches it
    (tmp_path / "j.journal").write_bytes(bytes(flipped))
    got = read_journal(tmp_path / "j.journal")
    assert len(got.records) == 3 and "checksum" in got.problem


def test_a_crash_loses_no_accepted_edit_and_keeps_undo(tmp_path, tiny_toml):
    path = tmp_path / "s.hgsession"
    with Session(str(tiny_toml), autoplan=False) as s:
        saver = s.autosave(path, journal=True, delay=60, min_interval=60)  # no later snapshot
        for k in range(1, 40):
            scripted_edit(s, k, seed=11)
        copy = _crash_copy(tmp_path, path.name, tmp_path / "crash")
        resumed = load_session(copy)
        try:
            assert resumed.state == s.state
            assert resumed.snapshot().undo == s.snapshot().undo
            assert resumed.snapshot().redo == s.snapshot().redo
        finally:
            resumed.close()
        assert saver.close()
    assert not journal_path(path).exists()  # a clean close leaves the snapshot alone
    assert read_session_file(path).journal is None


def test_a_snapshot_clears_the_journal(tmp_path, tiny_toml):
    path = tmp_path / "s.hgsession"
    with Session(str(tiny_toml), autoplan=False) as s:
        saver = s.autosave(path, journal=True, delay=60, min_interval=60)
        oid = s.add_obstacle((0.9, 0.0, 0.5), (0.1, 0.1, 0.1))
        s.move_obstacle(oid, (1.0, 0.1, 0.5))
        assert len(read_journal(journal_path(path)).records) == 2
        assert saver.flush()
        assert read_journal(journal_path(path)).records == []
        s.undo()
        assert [r["op"] for r in read_journal(journal_path(path)).records] == ["undo"]
        saver.close()


def test_history_survives_a_clean_restart_and_is_bounded(tmp_path, tiny_toml):
    path = tmp_path / "s.hgsession"
    with Session(str(tiny_toml), autoplan=False, history_limit=5) as s:
        for i in range(8):
            s.set_goal((1.0 + 0.05 * i, 0.0, 0.28))
        s.undo()
        with s.autosave(path, journal=True):
            pass
        saved = read_session_file(path)
        assert len(saved.undo) == 4 and len(saved.redo) == 1  # 5 kept, 1 undone
    again = load_session(path)
    try:
        assert again.state.goal.position[0] == pytest.approx(1.3)
        assert again.redo() and again.state.goal.position[0] == pytest.approx(1.35)
        for _ in range(6):
            again.undo()
        assert again.state.goal.position[0] == pytest.approx(1.1)  # 5 steps back from 1.35
    finally:
        again.close()


def test_a_journal_of_another_save_is_ignored(tmp_path, tiny_toml):
    path = tmp_path / "s.hgsession"
    with Session(str(tiny_toml), autoplan=False) as s:
        with s.autosave(path, journal=True, delay=60, min_interval=60):
            s.set_goal((1.2, 0.1, 0.28))
            stale = journal_path(path).read_bytes()  # journal of the first run
        saver = s.autosave(path, journal=True, delay=60, min_interval=60)
        copy = _crash_copy(tmp_path, path.name, tmp_path / "crash")
        journal_path(copy).write_bytes(stale)  # an old journal copied back beside it
        report = replay_journal(s, read_session_file(copy))
        assert report.applied == 0 and "another save" in report.note
        saver.close()


def test_an_edit_the_journal_cannot_take_is_refused(tmp_path, tiny_toml):
    path = tmp_path / "s.hgsession"
    with Session(str(tiny_toml), autoplan=False) as s:
        saver = s.autosave(path, journal=True)
        before = s.state
        saver._journal.close()  # the disk goes away under it
        with pytest.raises(SessionError, match="could not be journaled"):
            s.add_obstacle((0.9, 0.0, 0.5), (0.1, 0.1, 0.1))
        assert s.state == before and s.snapshot().undo == ()
        saver.session.edits.detach_journal()
        saver.close()


def test_sigkill_mid_stream_loses_no_acknowledged_edit(tmp_path):
    """A few rounds here; benchmarks/soak_kill.py runs >= 50 (docs/benchmarks.md)."""
    report = run_kills(4, tmp_path / "kill", seed=5, torn_every=2)
    assert report.failures == [] and report.lost == 0, report.summary()
    assert report.kills == 4 and report.acked > 0
    assert report.torn_injected == report.torn_recovered >= 1
