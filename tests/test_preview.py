"""Preview and commit (issue 11), headless: a drag in progress is only previewed (the global
path, nothing learned, nothing in the history, failures quiet); a committed edit plans and,
with `learn_on_edit`, learns."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from _app_scenes import tiny_scene

from hyperguider import Session, SessionError
from hyperguider.planning import world as world_mod
from hyperguider.session import (
    EditApplied,
    IterationFinished,
    LearningFinished,
    PlanningFailed,
    PreviewReady,
    Status,
    StatusChanged,
)

BOX_ON_PATH = ((0.5, 0.0, 0.1), (0.2, 0.2, 0.2))
"""On the tiny scene's straight path: the local planner learns around it."""


@pytest.fixture(scope="module")
def session():
    # Learning on a committed edit is tested here, so the global path must walk into the box:
    # the heading-aware search (on by default since issue 21) routes the body around it and
    # the local planner then walks it in one request, learning nothing.
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(world_mod, "HEADING_AWARE", False)
        s = Session(tiny_scene("preview"))
    with s:
        assert s.wait(300) and s.snapshot().result is not None
        yield s


def _collect(session):
    events: list = []
    lock = threading.Lock()

    def cb(e):
        with lock:
            events.append(e)

    return events, session.subscribe(cb)


def test_preview_learns_nothing_and_keeps_state_history_and_result(session):
    snap0 = session.snapshot()
    events, unsub = _collect(session)
    goal = session.state.goal
    try:
        for k in range(10):
            target = goal.xyz + np.array([0.0, 0.03 * k, 0.0])
            session.set_goal(target, goal.yaw, preview=True)
        assert session.wait(60)
    finally:
        unsub()
    previews = [e for e in events if isinstance(e, PreviewReady)]
    assert previews and all(p.ok for p in previews)
    assert [p.seq for p in previews] == sorted(p.seq for p in previews)
    last = previews[-1]
    assert np.linalg.norm(last.points[-1][:2] - target[:2]) < 0.1  # ends at the newest pose
    assert last.version == snap0.state.version
    # Nothing else happened: no edit, no iteration, no learning, no status change.
    others = [type(e).__name__ for e in events if not isinstance(e, PreviewReady)]
    assert others == []
    snap = session.snapshot()
    assert snap.state == snap0.state and snap.state.version == snap0.state.version
    assert snap.history == snap0.history  # the iteration counter did not move
    assert snap.result is snap0.result  # the committed plan stays on show
    for now, before in (
        (snap.position_weights, snap0.position_weights),
        (snap.action_weights, snap0.action_weights),
    ):
        assert np.array_equal(now[0], before[0]) and np.array_equal(now[1], before[1])


def test_preview_failures_are_quiet(session):
    oid = session.add_obstacle((0.9, -0.5, 0.1), (0.2, 0.2, 0.2))
    assert session.wait(120)
    status0 = (session.snapshot().status, session.snapshot().detail)
    events, unsub = _collect(session)
    try:
        # Refused before planning: inside scene geometry, outside the map.
        session.set_goal((0.5, 0.55, 0.05), preview=True)
        session.set_start((40.0, 0.0, 0.3), preview=True)
        # Refused on the planner thread: the box dragged onto the start.
        session.move_obstacle(oid, session.state.start.xyz, preview=True)
        assert session.wait(60)
    finally:
        unsub()
    previews = [e for e in events if isinstance(e, PreviewReady)]
    assert len(previews) == 3 and not any(p.ok for p in previews)
    assert "inside" in previews[0].message and "outside the map" in previews[1].message
    assert f"inside obstacle {oid}" in previews[2].message
    assert previews[2].focus == pytest.approx(session.state.start.xyz)
    assert not any(isinstance(e, PlanningFailed | StatusChanged) for e in events)
    snap = session.snapshot()
    assert (snap.status, snap.detail) == status0 and snap.status != Status.ERROR
    # Malformed input is still refused at once, as for any edit.
    with pytest.raises(SessionError):
        session.set_goal((np.nan, 0.0, 0.3), preview=True)
    session.remove_obstacle(oid)
    assert session.wait(120)


def test_a_preview_pre_empts_the_committed_plan_which_still_finishes(session):
    events, unsub = _collect(session)
    goal = session.state.goal
    try:
        session.set_goal(goal.xyz + np.array([0.0, 0.1, 0.0]), goal.yaw)  # commit: a plan
        session.set_goal(goal.xyz + np.array([0.0, 0.2, 0.0]), goal.yaw, preview=True)
        assert session.wait(120)
    finally:
        unsub()
    version = session.state.version
    assert any(isinstance(e, PreviewReady) for e in events)
    result = session.snapshot().result
    assert result is not None and result.version == version
    assert session.state.goal.position[1] == pytest.approx(goal.position[1] + 0.1)
    done = [e for e in events if isinstance(e, IterationFinished)]
    assert done and done[-1].version == version
    session.set_goal(goal.xyz, goal.yaw)
    assert session.wait(120)


def test_a_committed_edit_runs_learning_and_previews_do_not(session):
    session.learn_on_edit = 5
    events, unsub = _collect(session)
    try:
        oid = session.add_obstacle(*BOX_ON_PATH)
        assert session.wait(300)
        learned = (session.position_weights, session.action_weights)
        runs = [e for e in events if isinstance(e, LearningFinished)]
        assert len(runs) == 1 and runs[0].version == session.state.version
        iterations = runs[0].iterations
        assert [it.index for it in iterations] == list(range(1, len(iterations) + 1))
        assert session.snapshot().history == iterations
        assert len(learned[0]) == iterations[-1].position_weights > 0
        events.clear()
        for dx in (0.1, 0.2, 0.3):  # drag the box on: previews only
            session.move_obstacle(oid, np.add(BOX_ON_PATH[0], (dx, 0.0, 0.0)), preview=True)
        assert session.wait(60)
        assert not any(isinstance(e, EditApplied | LearningFinished) for e in events)
        assert session.position_weights == learned[0]
        assert session.action_weights == learned[1]
        assert session.snapshot().history == iterations
    finally:
        unsub()
        session.learn_on_edit = 0
    with pytest.raises(SessionError):
        session.learn_on_edit = -1
