"""Reproducible learning (issue 8): the same script of edits and commands ends with the same
weights and path whatever the load, here simulated by delaying the planner thread."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from hyperguider import Session
from hyperguider.scene import load_scene
from hyperguider.session import JobKind, pipeline

SCENE = load_scene("stairs10")


def _script(session: Session) -> dict:
    """Edits that each start a background plan, then learning, as an operator would."""
    out = {}
    session.learn(10)
    session.add_obstacle((1.35, 0.0, 0.6), (0.2, 0.2, 0.2))
    out["box"] = session.learn(10).iterations
    goal = session.state.goal
    session.set_goal((goal.position[0], goal.position[1] + 0.2, goal.position[2]))
    time.sleep(1.0)  # undelayed, the background plan finishes here; delayed, it does not
    out["goal"] = session.learn(10).iterations
    session.add_obstacle((0.2, -0.5, 0.15), (0.2, 0.2, 0.2))
    session.set_start(session.state.start.position)  # a no-op edit
    session.undo()
    session.redo()
    out["redo"] = session.learn(3).iterations
    assert session.wait(120)
    snap = session.snapshot()
    out["weights"] = (snap.position_weights, snap.action_weights)
    out["path"] = np.array([s.position for s in snap.result.states])
    out["joints"] = np.array([s.joints for s in snap.result.states])
    return out


def _delayed(monkeypatch, seconds: float) -> None:
    """Background plans start `seconds` late, as on a machine under heavy load."""
    run = pipeline.Pipeline.run

    def slow(self, job, *args, **kwargs):
        if job.kind is JobKind.PLAN:
            time.sleep(seconds)
        return run(self, job, *args, **kwargs)

    monkeypatch.setattr(pipeline.Pipeline, "run", slow)


def _same_rows(a, b) -> None:
    """Iteration rows agree in everything but the measured time."""
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert (x.index, x.path_states, x.requests, x.position_weights, x.action_weights) == (
            y.index,
            y.path_states,
            y.requests,
            y.position_weights,
            y.action_weights,
        )


@pytest.mark.slow
def test_same_weights_and_path_with_a_delayed_planner_thread(monkeypatch):
    with Session(SCENE) as s:
        fast = _script(s)
    _delayed(monkeypatch, 2.0)
    with Session(SCENE) as s:
        slow = _script(s)
    for key in ("box", "goal", "redo"):
        _same_rows(fast[key], slow[key])
    for mine, theirs in zip(fast["weights"], slow["weights"], strict=True):
        assert np.array_equal(mine[0], theirs[0]) and np.array_equal(mine[1], theirs[1])
    assert len(fast["weights"][0][0]) > 0  # the script did learn something
    assert np.array_equal(fast["path"], slow["path"])
    assert np.array_equal(fast["joints"], slow["joints"])


def test_background_plans_never_commit_weights():
    with Session(SCENE) as s:
        assert s.wait(60) and s.result is not None
        s.add_obstacle((1.35, 0.0, 0.6), (0.2, 0.2, 0.2))
        assert s.wait(60) and s.result is not None
        assert s.result.stats.requests > 1  # it did learn inside the iteration ...
        assert len(s.position_weights) == 0  # ... but committed nothing
        first = s.learn(1).iterations[0]
        # learn() takes the finished background iteration as its first one.
        assert first.requests == s.snapshot().history[-1].requests
        assert len(s.position_weights) == first.position_weights > 0


def test_a_cancelled_iteration_leaves_no_weights(monkeypatch):
    started = threading.Event()
    release = threading.Event()
    run = pipeline.Pipeline.run

    def held(self, job, *args, **kwargs):
        started.set()
        release.wait(30)
        return run(self, job, *args, **kwargs)

    with Session(SCENE, autoplan=False) as s:
        s.add_obstacle((1.35, 0.0, 0.6), (0.2, 0.2, 0.2))
        monkeypatch.setattr(pipeline.Pipeline, "run", held)
        s.learn(5, wait=False)
        assert started.wait(30)
        s.plan()  # replaces the learning run while its first iteration is under way
        release.set()
        assert s.wait(60)
        assert len(s.position_weights) == 0 and len(s.action_weights) == 0
        assert s.result is not None and s.snapshot().history[-1].requests > 1
