"""The scripted Session: edits, events, cancellation, concurrency, undo/redo, bad input."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from hyperguider import InvalidPoseError, Session, SessionError
from hyperguider.session import (
    Edit,
    EditApplied,
    EditKind,
    GlobalPathReady,
    IterationFinished,
    PlanningFailed,
    Status,
    StatusChanged,
)


@pytest.fixture(scope="module")
def session():
    with Session("stairs10", autoplan=False) as s:
        yield s


def _collect(session):
    events: list = []
    lock = threading.Lock()

    def cb(e):
        with lock:
            events.append(e)

    return events, session.subscribe(cb)


def test_plan_publishes_global_path_then_iteration(session):
    events, unsub = _collect(session)
    try:
        session.plan()
        # The file's first plan: a cold numba cache compiles the heading-aware global search's
        # kernels (on by default since issue 21), over a minute on a loaded machine.
        assert session.wait(300)
    finally:
        unsub()
    kinds = [type(e) for e in events]
    assert GlobalPathReady in kinds and IterationFinished in kinds
    assert kinds.index(GlobalPathReady) < kinds.index(IterationFinished)
    g = next(e for e in events if isinstance(e, GlobalPathReady))
    assert g.cells.shape[1] == 3 and len(g.cells) > 10
    snap = session.snapshot()
    assert snap.result is not None and snap.result.version == snap.state.version
    assert snap.result.stats.reached_goal
    # The local path ends at the goal pose.
    end = snap.result.states[-1].position
    assert np.linalg.norm(end - snap.state.goal.xyz) < 0.05
    assert snap.status == "idle"


def test_bad_input_is_refused_and_state_kept(session):
    before = session.state
    with pytest.raises(SessionError):
        session.set_goal([math.nan, 0, 0])
    with pytest.raises(SessionError):
        session.add_obstacle([0, 0, 0], [0.2, -1, 0.2])
    with pytest.raises(SessionError):
        session.add_obstacle([0, 0, 0], [0.2, 0.2, math.inf])
    with pytest.raises(SessionError):
        session.set_start("not a position")
    with pytest.raises(InvalidPoseError, match="outside the map"):
        session.set_start([1e6, 0, 0.3])
    with pytest.raises(SessionError, match="no obstacle"):
        session.move_obstacle(12345, [0, 0, 0])
    assert session.state == before


def test_start_inside_obstacle_is_refused(session):
    oid = session.add_obstacle(session.state.goal.position, [0.3, 0.3, 0.3])
    try:
        with pytest.raises(InvalidPoseError, match=f"inside obstacle {oid}"):
            session.set_start(session.state.goal.position)
    finally:
        session.remove_obstacle(oid)
    session.wait(60)


def test_sealing_the_goal_reports_error_and_recovers(session):
    events, unsub = _collect(session)
    g = session.state.goal.xyz
    try:
        # A ring of boxes around the goal: it stays free but unreachable.
        ids = [
            session.add_obstacle(g + np.array(off), size, 0.0)
            for off, size in [
                ((0.45, 0, 0), (0.1, 1.0, 0.8)),
                ((-0.45, 0, 0), (0.1, 1.0, 0.8)),
                ((0, 0.45, 0), (1.0, 0.1, 0.8)),
                ((0, -0.45, 0), (1.0, 0.1, 0.8)),
            ]
        ]
        session.plan()
        assert session.wait(60)
        assert any(isinstance(e, PlanningFailed) for e in events)
        assert session.snapshot().status == "error"
        for oid in ids:
            session.remove_obstacle(oid)
        session.plan()
        assert session.wait(60)
        assert session.snapshot().status == "idle"
        result = session.snapshot().result
        assert result is not None and result.stats.reached_goal
    finally:
        unsub()


def test_edit_cancels_stale_work_and_result_matches_final_state(session):
    events, unsub = _collect(session)
    try:
        session.autoplan = True
        g = session.state.goal
        for dx in np.linspace(0.0, 0.1, 8):
            session.set_goal(g.xyz + np.array([0.0, dx, 0.0]))
        assert session.wait(60)
    finally:
        session.autoplan = False
        unsub()
    final = session.state.version
    done = [e for e in events if isinstance(e, IterationFinished)]
    assert done and done[-1].version == final
    assert session.snapshot().result.version == final
    # Far fewer full iterations than edits: stale ones were cancelled.
    assert len(done) < 8
    session.set_goal(g.xyz, g.yaw)


def test_concurrent_edits_from_threads_stay_consistent(session):
    errors = []

    def worker(seed):
        rng = np.random.default_rng(seed)
        try:
            for _ in range(20):
                oid = session.add_obstacle(
                    [rng.uniform(-0.5, 0.5), rng.uniform(-1.5, -1.0), 0.2], [0.1, 0.1, 0.1]
                )
                session.move_obstacle(oid, [rng.uniform(-0.5, 0.5), -1.2, 0.2])
                session.remove_obstacle(oid)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert session.state.obstacles == ()
    assert session.wait(60)
    # Versions are unique and increasing: 4 threads x 20 x 3 edits all applied.
    assert session.state.version >= 240


def test_undo_redo(session):
    base = session.state
    oid = session.add_obstacle([0.0, -1.2, 0.2], [0.2, 0.2, 0.2])
    session.resize_obstacle(oid, [0.3, 0.3, 0.3])
    assert session.state.obstacle(oid).size == (0.3, 0.3, 0.3)
    assert session.undo()
    assert session.state.obstacle(oid).size == (0.2, 0.2, 0.2)
    assert session.undo()
    assert session.state == base
    assert session.redo()
    assert session.state.obstacle(oid).size == (0.2, 0.2, 0.2)
    session.remove_obstacle(oid)
    assert not session.redo()  # a new edit clears the redo stack
    session.wait(60)


def test_subscriber_exception_does_not_break_planning(session):
    def bad(e):
        raise RuntimeError("subscriber bug")

    unsub = session.subscribe(bad)
    try:
        session.plan()
        assert session.wait(60)
        assert session.snapshot().status == "idle"
    finally:
        unsub()


def test_status_events_and_edit_events(session):
    events, unsub = _collect(session)
    try:
        oid = session.add_obstacle([0.0, -1.2, 0.2], [0.2, 0.2, 0.2])
        session.remove_obstacle(oid)
    finally:
        unsub()
    edits = [e for e in events if isinstance(e, EditApplied)]
    assert [e.what for e in edits] == ["add_obstacle", f"remove_obstacle {oid}"]
    # The typed record names the session's obstacle id, the one the XR and desktop edits use.
    assert [e.edit for e in edits] == [
        Edit(EditKind.ADD_OBSTACLE, obstacle=oid),
        Edit(EditKind.REMOVE_OBSTACLE, obstacle=oid),
    ]
    assert edits[1].version == edits[0].version + 1
    statuses = [e for e in events if isinstance(e, StatusChanged)]
    assert all(isinstance(e.status, Status) for e in statuses)
    assert isinstance(session.snapshot().status, Status)
    assert not [e for e in statuses if e.status is Status.ERROR]
