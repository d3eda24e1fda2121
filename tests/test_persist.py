"""Session files and autosave: round trips, damaged files, kill -9 mid-save, debouncing."""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import subprocess
import textwrap
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from _proc import Lines, popen

from hyperguider import Session, SessionError
from hyperguider.atomic import atomic_write, temp_files
from hyperguider.mapping import ActionWeights, PositionWeights
from hyperguider.planning.learning import IterationStats
from hyperguider.planning.reasons import StopReason
from hyperguider.scene import load_scene
from hyperguider.session import (
    EditState,
    SceneRef,
    fileformat,
    load_session,
    read_session_file,
    resume_into,
    save_session,
    write_session_file,
)
from hyperguider.session import autosave as autosave_module
from hyperguider.session import state as session_state
from hyperguider.session.autosave import Autosaver
from hyperguider.session.fileformat import SESSION_VERSION

TINY_TOML = """
[scene]
name = "tiny-persist"
robot = "go1"

[scene.ground]
min = [-1.5, -1.0]
max = [1.5, 1.0]

[scene.start]
position = [-0.9, 0.0, 0.28]

[scene.goal]
position = [0.9, 0.0, 0.28]

[[box]]
center = [0.2, 0.55, 0.15]
size = [0.4, 0.5, 0.3]
"""


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("scene") / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


@pytest.fixture(scope="module")
def session(scene_file):
    with Session(str(scene_file), autoplan=False) as s:
        yield s


@pytest.fixture(scope="module")
def base_state(session) -> EditState:
    return session.state


@pytest.fixture
def fresh(session, base_state):
    """The shared session back at its scene defaults, no weights, after the test too."""
    base = base_state
    session.wait(30)
    session.restore(base)
    session.reset_weights()
    yield session
    session.wait(30)
    session.restore(base)
    session.reset_weights()


def _sample_weights(shape) -> tuple[PositionWeights, ActionWeights]:
    rng = np.random.default_rng(7)
    pos, act = PositionWeights(), ActionWeights()
    for _ in range(40):
        cell = tuple(int(rng.integers(0, n)) for n in shape)
        pos.add(cell, float(rng.uniform(0.1, 3.0)))
        act.add((*cell, int(rng.integers(0, 26))), float(rng.uniform(0.1, 3.0)))
    return pos, act


def _edit(session: Session) -> None:
    session.add_obstacle([0.3, -0.55, 0.15], [0.3, 0.3, 0.3], 0.4)
    session.add_obstacle([-0.3, 0.6, 0.1], [0.2, 0.3, 0.2])
    session.add_waypoint([-0.2, -0.3, 0.28])
    session.set_goal([1.0, 0.1, 0.28], 0.5)
    session.set_weights(*_sample_weights(session.world.spec.shape))


# ================================================================== round trip
def test_round_trip_restores_state_weights_and_the_same_plan(fresh, tmp_path):
    _edit(fresh)
    fresh.plan()
    assert fresh.wait(60)
    assert fresh.snapshot().result is not None and fresh.snapshot().result.stats.reached_goal
    path = tmp_path / "s.hgsession"
    save_session(fresh, path)

    file = read_session_file(path)
    assert file.version == SESSION_VERSION and file.robot == "go1"
    assert file.scene.name == "tiny-persist" and file.scene.builtin is None
    assert file.voxel_size == fresh.world.voxel_size
    assert file.state == fresh.state
    assert file.position_weights == fresh.position_weights and len(file.position_weights) > 30
    assert file.action_weights == fresh.action_weights
    assert file.result == fileformat.ResultSummary.of(fresh.snapshot().result)
    assert file.result.stats.path_states == len(fresh.snapshot().result.states)
    assert file.history == fresh.snapshot().history

    loaded = load_session(path)
    try:
        assert loaded is not fresh and loaded.scene is not fresh.scene
        assert loaded.state == fresh.state
        assert loaded.position_weights == fresh.position_weights
        assert loaded.action_weights == fresh.action_weights
        loaded.plan()
        assert loaded.wait(60)
        fresh.plan()
        assert fresh.wait(60)
        a, b = fresh.snapshot().result, loaded.snapshot().result
        assert a is not None and b is not None
        np.testing.assert_array_equal(a.global_plan.cells, b.global_plan.cells)
        assert len(a.states) == len(b.states)
        np.testing.assert_array_equal(
            np.array([s.position for s in a.states]), np.array([s.position for s in b.states])
        )
    finally:
        loaded.close()


def test_builtin_scene_is_referenced_by_name():
    ref = SceneRef.of(load_scene("stairs10"))
    assert ref.builtin == "stairs10" and ref.path is not None and ref.path.is_file()


def test_resume_into_refuses_another_scene_or_voxel_size(fresh, tmp_path):
    save_session(fresh, tmp_path / "a.json")
    file = read_session_file(tmp_path / "a.json")
    before = fresh.state
    with pytest.raises(SessionError, match="saved for scene 'elsewhere'"):
        resume_into(fresh, replace(file, scene=SceneRef("elsewhere")))
    with pytest.raises(SessionError, match="voxel size 0.1"):
        resume_into(fresh, replace(file, voxel_size=0.1))
    with pytest.raises(SessionError, match="saved for robot 'b1'"):
        resume_into(fresh, replace(file, robot="b1"))
    assert fresh.state == before


def test_resume_is_one_undoable_edit(fresh, tmp_path):
    _edit(fresh)
    edited = fresh.state
    save_session(fresh, tmp_path / "b.json")
    fresh.clear_obstacles()
    fresh.reset_weights()
    resume_into(fresh, tmp_path / "b.json")
    assert fresh.state == edited and len(fresh.position_weights) > 0
    assert fresh.undo() and fresh.state.obstacles == ()


def test_in_memory_scene_needs_a_factory(fresh, tmp_path):
    path = tmp_path / "m.json"
    _edit(fresh)
    write_session_file(
        path,
        scene_ref=SceneRef("tiny-persist"),
        robot="go1",
        voxel_size=fresh.world.voxel_size,
        state=fresh.state,
        position_weights=fresh.position_weights,
        action_weights=fresh.action_weights,
    )
    with pytest.raises(SessionError, match="built in memory"):
        load_session(path)
    made = []

    def factory(file):
        made.append(file)
        return Session(fresh.scene, file.robot, voxel_size=file.voxel_size, autoplan=False)

    with load_session(path, session_factory=factory) as s:
        assert made and s.state == fresh.state and s.action_weights == fresh.action_weights
        assert read_session_file(path).result is None


# ================================================================== stop reasons
_ROW = {
    "index": 1,
    "time_s": 0.5,
    "path_states": 40,
    "requests": 3,
    "position_weights": 2,
    "action_weights": 2,
    "reached_goal": False,
    "path_length_m": 0.4,
}


def test_stop_reasons_are_saved_by_name_and_read_back_as_enums(fresh, tmp_path):
    cut = IterationStats(
        **_ROW,
        partial_reason="gave up after 3 global plan requests (max_requests)",
        stop_reason=StopReason.MAX_REQUESTS,
    )
    fresh.edits.resume((), fresh.state, (), (cut,))
    path = tmp_path / "named.hgsession"
    save_session(fresh, path)
    (saved,) = json.loads(path.read_text())["history"]
    assert saved["stop_reason"] == "max_requests" and saved["partial_reason"].startswith("gave up")
    (back,) = read_session_file(path).history
    assert back == cut and back.stop_reason is StopReason.MAX_REQUESTS


def test_a_file_from_before_stop_reasons_had_names_still_loads(fresh, tmp_path):
    doc = _valid_doc(fresh, tmp_path)
    texts = {
        "stopped after 40 propagated states (max_states)": StopReason.MAX_STATES,
        "stopped after the iteration's 2 s time budget": StopReason.TIME_BUDGET,
        "gave up after 3 global plan requests (max_requests)": StopReason.MAX_REQUESTS,
        "the global search budget ran out before the goal": StopReason.SEARCH_BUDGET,
        "the robot cannot stand at the goal (1.0, 0.1, 0.28) (trunk); move the goal": (
            StopReason.GOAL_BLOCKED
        ),
        "no global path after learning around (0.2, 0.0, 0.3): no path": StopReason.NO_GLOBAL_PATH,
        "stopped (collision)": StopReason.STUCK,
        "a sentence no planner wrote": StopReason.UNKNOWN,
    }
    doc["history"] = [dict(_ROW, index=i + 1, partial_reason=t) for i, t in enumerate(texts)]
    doc["history"].append(dict(_ROW, index=len(texts) + 1, reached_goal=True))
    path = tmp_path / "old.hgsession"
    path.write_text(json.dumps(doc))
    history = read_session_file(path).history
    assert [h.stop_reason for h in history] == [*texts.values(), StopReason.REACHED]
    with load_session(path) as s:
        assert s.snapshot().history == history


def test_an_unknown_stop_reason_is_one_error_naming_the_field(fresh, tmp_path):
    doc = _valid_doc(fresh, tmp_path)
    doc["history"] = [dict(_ROW, partial_reason="", stop_reason="tired")]
    path = tmp_path / "bad.hgsession"
    path.write_text(json.dumps(doc))
    with pytest.raises(SessionError, match=r"history\[0\]\.stop_reason: must be one of .*'tired'"):
        read_session_file(path)


# ================================================================== damaged files
def _valid_doc(session, tmp_path) -> dict:
    _edit(session)
    path = tmp_path / "valid.json"
    save_session(session, path)
    return json.loads(path.read_text())


def _mutations(doc: dict) -> dict[str, bytes]:
    """Named broken variants of a valid session document."""

    def variant(fn) -> bytes:
        d = json.loads(json.dumps(doc))
        fn(d)
        return json.dumps(d).encode()

    text = json.dumps(doc).encode()
    out = {
        "empty": b"",
        "garbage": bytes(random.Random(1).getrandbits(8) for _ in range(300)),
        "not-utf8": b"\xff\xfe{\x00",
        "a list": b"[1, 2, 3]",
        "deep nesting": b"[" * 100000 + b"]" * 100000,
        "nan literal": text.replace(b'"voxel_size":', b'"voxel_size":NaN,"x":'),
        "infinity literal": text.replace(b'"next_id":', b'"next_id":Infinity,"y":'),
        "huge float": text.replace(b'"voxel_size":', b'"voxel_size":1e999,"x":'),
    }
    for cut in [*range(1, len(text), len(text) // 8), len(text) - 1]:
        out[f"truncated at {cut}"] = text[:cut]
    edits = {
        "wrong format": lambda d: d.update(format="something-else"),
        "future version": lambda d: d.update(version=SESSION_VERSION + 1),
        "version zero": lambda d: d.update(version=0),
        "version string": lambda d: d.update(version="1"),
        "no state": lambda d: d.pop("state"),
        "no weights": lambda d: d.pop("weights"),
        "no voxel size": lambda d: d.pop("voxel_size"),
        "no start": lambda d: d["state"].pop("start"),
        "no goal yaw": lambda d: d["state"]["goal"].pop("yaw"),
        "obstacles not a list": lambda d: d["state"].update(obstacles={}),
        "obstacle size negative": lambda d: d["state"]["obstacles"][0].update(size=[1, -1, 1]),
        "obstacle size zero": lambda d: d["state"]["obstacles"][0].update(size=[0, 1, 1]),
        "obstacle center short": lambda d: d["state"]["obstacles"][0].update(center=[1, 2]),
        "obstacle id bool": lambda d: d["state"]["obstacles"][0].update(id=True),
        "obstacle yaw string": lambda d: d["state"]["obstacles"][0].update(yaw="0.3"),
        "duplicate ids": lambda d: d["state"]["waypoints"][0].update(
            id=d["state"]["obstacles"][0]["id"]
        ),
        "next_id too small": lambda d: d["state"].update(next_id=1),
        "voxel size negative": lambda d: d.update(voxel_size=-0.05),
        "robot number": lambda d: d.update(robot=3),
        "scene a string": lambda d: d.update(scene="tiny"),
        "negative weight": lambda d: d["weights"]["position"]["values"].__setitem__(0, -1.0),
        "action index 26": lambda d: d["weights"]["action"]["keys"][0].__setitem__(3, 26),
        "float key": lambda d: d["weights"]["position"]["keys"][0].__setitem__(0, 1.5),
        "keys values mismatch": lambda d: d["weights"]["action"]["values"].pop(),
        "duplicate weight key": lambda d: d["weights"]["position"]["keys"].__setitem__(
            1, d["weights"]["position"]["keys"][0]
        ),
        "result stats missing": lambda d: d.update(result={"trunk": []}),
        "history wrong type": lambda d: d.update(history=[{"index": "one"}]),
        "too many obstacles": lambda d: d["state"].update(
            obstacles=[
                {"id": i + 1, "center": [0, 0, 0], "size": [1, 1, 1], "yaw": 0}
                for i in range(session_state.MAX_OBSTACLES + 1)
            ],
            waypoints=[],
            next_id=session_state.MAX_OBSTACLES + 2,
        ),
    }
    out.update({name: variant(fn) for name, fn in edits.items()})
    return out


def test_damaged_files_raise_session_error_and_stay_untouched(fresh, tmp_path):
    doc = _valid_doc(fresh, tmp_path)
    state_before = fresh.state
    cases = _mutations(doc)
    assert len(cases) >= 45
    for i, (name, data) in enumerate(cases.items()):
        path = tmp_path / f"bad{i}.json"
        path.write_bytes(data)
        stamp = path.stat().st_mtime_ns
        with pytest.raises(SessionError) as info:
            read_session_file(path)
        message = str(info.value)
        assert str(path) in message, name
        assert len(message) > len(str(path)) + 10, name
        with pytest.raises(SessionError):
            load_session(path)
        with pytest.raises(SessionError):
            resume_into(fresh, path)
        assert path.read_bytes() == data, name
        assert path.stat().st_mtime_ns == stamp, name
    assert fresh.state == state_before


def test_error_messages_name_the_field(fresh, tmp_path):
    doc = _valid_doc(fresh, tmp_path)
    cases = _mutations(doc)
    expect = {
        "future version": "newer HyperGuider",
        "obstacle size negative": "state.obstacles[0]",
        "obstacle center short": "state.obstacles[0].center",
        "no goal yaw": "state.goal.yaw",
        "nan literal": "NaN",
        "huge float": "too large",
        "truncated at 1": "truncated",
        "action index 26": "weights.action.keys[0][3]",
        "too many obstacles": "at most",
    }
    for name, fragment in expect.items():
        path = tmp_path / "named.json"
        path.write_bytes(cases[name])
        with pytest.raises(SessionError, match=None) as info:
            read_session_file(path)
        assert fragment in str(info.value), (name, str(info.value))


def test_missing_file_and_folder(tmp_path):
    with pytest.raises(SessionError, match="not found"):
        read_session_file(tmp_path / "nope.json")
    with pytest.raises(SessionError, match="folder"):
        read_session_file(tmp_path)


def test_unwritable_content_is_refused_before_touching_the_file(fresh, tmp_path):
    path = tmp_path / "keep.json"
    save_session(fresh, path)
    data = path.read_bytes()
    with pytest.raises(SessionError, match="JSON"):
        save_session(fresh, path, meta={"bad": float("nan")})
    with pytest.raises(SessionError, match="JSON"):
        save_session(fresh, path, meta={"bad": object()})
    assert path.read_bytes() == data and temp_files(path) == []


def test_write_failure_leaves_old_file_and_no_temp(fresh, tmp_path, monkeypatch):
    path = tmp_path / "full.json"
    save_session(fresh, path)
    data = path.read_bytes()
    fresh.add_obstacle([0.5, -0.5, 0.1], [0.2, 0.2, 0.2])

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(SessionError, match="No space left"):
        save_session(fresh, path)
    monkeypatch.undo()
    assert path.read_bytes() == data and temp_files(path) == []
    with pytest.raises(SessionError, match="cannot write"):
        save_session(fresh, tmp_path / "no-such-folder" / "s.json")


def test_stale_temp_cleanup_touches_only_dead_writers_of_its_own_path(tmp_path):
    target = tmp_path / "s.json"
    dead = tmp_path / ".s.json.99999999.abc123.tmp"  # beyond any pid_max: not running
    live = tmp_path / f".s.json.{os.getppid()}.abc123.tmp"  # the test runner's parent
    foreign = tmp_path / ".s.json.1.99999999.abc123.tmp"  # a temporary of "s.json.1"
    for p in (dead, live, foreign):
        p.write_bytes(b"partial")
    assert temp_files(target) == sorted([dead, live])
    atomic_write(target, b"{}")
    assert not dead.exists() and live.exists() and foreign.exists()
    assert target.read_bytes() == b"{}"


# ================================================================== kill -9 mid-save
_WRITER = textwrap.dedent(
    """
    import os, sys
    from hyperguider.mapping import ActionWeights, PositionWeights
    from hyperguider.mapping.obstacles import BoxObstacle
    from hyperguider.pose import Pose
    from hyperguider.session import EditState
    from hyperguider.session import SceneRef, read_session_file, write_session_file

    path = sys.argv[1]
    base = read_session_file(path)  # load the session once, before any fork

    def box(j):
        return BoxObstacle((j * 0.001, 0.5, 0.25), (0.1, 0.1, 0.1), 0.0)

    def writer():
        n = read_session_file(path).meta["counter"]  # continue from the newest complete file
        obstacles = list(base.state.obstacles)
        pos = base.position_weights.copy()
        for j in range(len(obstacles) + 1, n + 1):
            obstacles.append((j, box(j)))
            pos.set((j, 0, 0), float(j))
        while True:
            n += 1
            obstacles.append((n, box(n)))
            pos.set((n, 0, 0), float(n))
            state = EditState(base.state.start, base.state.goal, tuple(obstacles), (), n + 1)
            write_session_file(
                path, scene_ref=SceneRef("kill"), robot="go1", voxel_size=0.05, state=state,
                position_weights=pos, action_weights=ActionWeights(), meta={"counter": n},
            )

    print("ready", flush=True)
    for line in sys.stdin:
        cmd, *arg = line.split()
        if cmd == "spawn":
            pid = os.fork()
            if pid == 0:
                try:
                    writer()
                finally:
                    os._exit(1)
            print(pid, flush=True)
        elif cmd == "reap":
            _, status = os.waitpid(int(arg[0]), 0)
            print("reaped", status, flush=True)
    """
)


def _check_complete(path: Path) -> int:
    """The file is a complete version: its counter matches everything it holds."""
    file = read_session_file(path)
    n = file.meta["counter"]
    assert len(file.state.obstacles) == n and file.state.next_id == n + 1
    assert [k for k, _ in file.state.obstacles] == list(range(1, n + 1))
    for j, b in file.state.obstacles:
        assert b.center == (j * 0.001, 0.5, 0.25)
    assert len(file.position_weights) == n
    assert all(file.position_weights.get((j, 0, 0)) == j for j in range(1, n + 1))
    return n


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_kill_9_mid_save_never_leaves_a_broken_file(session, tmp_path):
    path = tmp_path / "killed.json"
    write_session_file(
        path,
        scene_ref=SceneRef("kill"),
        robot="go1",
        voxel_size=0.05,
        state=EditState(session.state.start, session.state.goal),
        position_weights=PositionWeights(),
        action_weights=ActionWeights(),
        meta={"counter": 0},
    )
    proc = popen(["-c", _WRITER, str(path)], stdin=subprocess.PIPE)
    out = Lines(proc.stdout)
    rng = random.Random(1234)
    kills, mid_save, last = 0, 0, 0
    try:
        assert out.next(60) == "ready"
        # At least 30 kills, and on until 3 of them landed inside a write (how often one
        # does depends on the machine's speed), within 120 kills.
        while (kills < 30 or mid_save < 3) and kills < 120:
            proc.stdin.write("spawn\n")
            proc.stdin.flush()
            pid = int(out.next(30))
            time.sleep(rng.uniform(0.02, 0.12))
            os.kill(pid, signal.SIGKILL)
            proc.stdin.write(f"reap {pid}\n")
            proc.stdin.flush()
            assert out.next(30).startswith("reaped")
            kills += 1
            temps = temp_files(path)
            assert len(temps) <= 1, temps
            mid_save += bool(temps)
            n = _check_complete(path)
            assert n >= last  # never an older version than one already seen
            last = n
    finally:
        proc.stdin.close()
        proc.wait(timeout=10)
    print(f"{kills} kills, {mid_save} inside a write, final counter {last}")
    assert kills >= 25
    assert last > kills  # the writers made progress between kills
    assert mid_save >= 3, "no kill landed inside a write; the test proves nothing"
    # The next ordinary save removes the dead writer's temporary file.
    save_session(session, path)
    assert temp_files(path) == []


# ================================================================== autosave
def test_autosave_coalesces_a_burst_into_one_write_of_the_latest_state(fresh, tmp_path):
    path = tmp_path / "auto.json"
    # A debounce window far longer than the burst: nothing is written during it, and the one
    # write (here on close) holds the latest state.
    saver = Autosaver(fresh, path, delay=60.0, min_interval=0.0)
    try:
        oid = fresh.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])
        for i in range(100):
            fresh.move_obstacle(oid, [0.3, -0.5 + 0.001 * i, 0.15])
        assert saver.writes == 0 and saver.dirty and not path.exists()
    finally:
        assert saver.close()
    assert saver.writes == 1
    assert read_session_file(path).state == fresh.state


def test_autosave_rate_is_limited_during_continuous_edits(fresh, tmp_path):
    """At most one write per min_interval: with a long interval, continuous edits after the
    first write wait (the measured rate is benchmarks/bench_autosave.py's business)."""
    path = tmp_path / "rate.json"
    saver = Autosaver(fresh, path, delay=0.0, min_interval=60.0)
    try:
        oid = fresh.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])
        deadline = time.monotonic() + 30
        while saver.writes == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert saver.writes == 1
        for i in range(50):
            fresh.move_obstacle(oid, [0.3, -0.5 + 0.0001 * i, 0.15])
            time.sleep(0.005)
        assert saver.writes == 1 and saver.dirty
    finally:
        saver.close()
    assert saver.writes == 2  # the last state, on close
    assert read_session_file(path).state == fresh.state


def test_autosave_after_planning_iteration(fresh, tmp_path):
    path = tmp_path / "plan.json"
    with Autosaver(fresh, path, delay=0.0, min_interval=0.0) as saver:
        fresh.plan()
        assert fresh.wait(60)
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            if path.exists() and read_session_file(path).result is not None:
                break
            time.sleep(0.02)
        assert saver.writes >= 1, (
            saver.failures,
            saver.last_error,
            fresh.snapshot().status,
            fresh.snapshot().result,
        )
    file = read_session_file(path)
    assert file.result is not None and file.result.stats == fresh.snapshot().result.stats


def test_autosave_never_blocks_the_session_during_a_slow_write(fresh, tmp_path, monkeypatch):
    real = autosave_module.save_session
    writing = threading.Event()
    release = threading.Event()

    def stuck(*args, **kwargs):
        writing.set()
        release.wait(60)  # the disk hangs until the edits below are done
        real(*args, **kwargs)

    monkeypatch.setattr(autosave_module, "save_session", stuck)
    with Autosaver(fresh, tmp_path / "slow.json", delay=0.0, min_interval=0.0):
        oid = fresh.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])
        assert writing.wait(30)
        v0 = fresh.state.version
        for i in range(1, 21):
            fresh.move_obstacle(oid, [0.3, -0.5 + 0.001 * i, 0.15])
        # Every edit returned while the write was still stuck: edits never wait for the disk.
        assert fresh.state.version == v0 + 20 and not release.is_set()
        release.set()
    assert read_session_file(tmp_path / "slow.json").state == fresh.state


def test_autosave_failures_are_reported_not_raised_and_recover(fresh, tmp_path):
    folder = tmp_path / "later"
    errors: list[Exception] = []
    saver = Autosaver(
        fresh, folder / "s.json", delay=0.0, min_interval=0.0, retry_interval=0.05,
        on_error=errors.append,
    )  # fmt: skip
    try:
        fresh.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])  # must not raise
        deadline = time.monotonic() + 5
        while not errors and time.monotonic() < deadline:
            time.sleep(0.02)
        assert errors and isinstance(errors[0], SessionError)
        assert "cannot write" in str(errors[0]) and isinstance(saver.last_error, SessionError)
        assert saver.dirty and saver.writes == 0
        folder.mkdir()
        deadline = time.monotonic() + 5
        while saver.writes == 0 and time.monotonic() < deadline:
            time.sleep(0.02)  # the retry, without any new edit
        assert saver.writes >= 1 and saver.last_error is None and not saver.dirty
        assert read_session_file(folder / "s.json").state == fresh.state
    finally:
        saver.close()


def test_autosave_flush_writes_now(fresh, tmp_path):
    path = tmp_path / "flush.json"
    saver = Autosaver(fresh, path, delay=10.0, min_interval=10.0)
    try:
        fresh.add_obstacle([0.3, -0.5, 0.15], [0.2, 0.2, 0.3])
        assert not path.exists()
        assert saver.flush()
        assert read_session_file(path).state == fresh.state
    finally:
        saver.close()
    assert saver.writes == 1
    with pytest.raises(SessionError, match="min_interval"):
        Autosaver(fresh, path, min_interval=float("nan"))
