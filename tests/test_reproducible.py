"""Reproducible learning (issue 8): the same script of edits and commands ends with the same
weights and path whatever the load. The script runs twice, at the two extremes of timing:
once every background plan has finished before the next `learn()`, once no background plan
computes anything before the `learn()` that follows it."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from hyperguider import Session
from hyperguider.planning import world as world_mod
from hyperguider.scene import load_scene
from hyperguider.session import JobKind, pipeline, scheduler

SCENE = load_scene("stairs10")
BOX_ON_PATH = ((1.35, 0.0, 0.6), (0.2, 0.2, 0.2))
"""A 0.2 m box on the 5th tread: the local planner learns around it (several requests)."""


@pytest.fixture(autouse=True)
def _position_only_global_search(monkeypatch):
    """Learning is what these tests reproduce, so the global path must walk into the box: the
    heading-aware search (on by default since issue 21) already routes the body around it,
    and the local planner then walks it in one request, learning nothing."""
    monkeypatch.setattr(world_mod, "HEADING_AWARE", False)


def _script(session: Session) -> dict:
    """Edits that each start a background plan, then learning, as an operator would."""
    out = {}
    out["first"] = session.learn(10).iterations
    session.add_obstacle(*BOX_ON_PATH)
    out["box"] = session.learn(10).iterations
    goal = session.state.goal
    session.set_goal((goal.position[0], goal.position[1] + 0.3, goal.position[2]))
    out["goal"] = session.learn(10).iterations
    session.add_obstacle((0.2, -0.5, 0.15), (0.2, 0.2, 0.2))
    session.set_start(session.state.start.position)  # a no-op edit
    session.undo()
    session.redo()
    out["redo"] = session.learn(3).iterations
    assert session.wait(300)
    snap = session.snapshot()
    out["weights"] = (snap.position_weights, snap.action_weights)
    out["path"] = np.array([s.position for s in snap.result.states])
    out["joints"] = np.array([s.joints for s in snap.result.states])
    return out


def _plans_finish_first(monkeypatch) -> None:
    """`learn()` is asked only once the planner is idle: every background plan finished."""
    learn = Session.learn

    def after_plans(self, *args, **kwargs):
        assert self.wait(300)
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(Session, "learn", after_plans)


def _learn_comes_first(monkeypatch) -> None:
    """A background plan computes nothing until the next `learn()` was asked for (or it was
    cancelled): the planner thread of a machine under heavy load."""
    calls = [0]
    cond = threading.Condition()
    learn = scheduler.Scheduler.learn

    def counted(self, n):
        ticket = learn(self, n)
        with cond:
            calls[0] += 1
            cond.notify_all()
        return ticket

    run = pipeline.Pipeline.run

    def held(self, job, *args, **kwargs):
        if job.kind is JobKind.PLAN:
            with cond:
                seen = calls[0]
                deadline = time.monotonic() + 30
                while calls[0] == seen and not job.cancel[0] and time.monotonic() < deadline:
                    cond.wait(0.05)
        return run(self, job, *args, **kwargs)

    monkeypatch.setattr(scheduler.Scheduler, "learn", counted)
    monkeypatch.setattr(pipeline.Pipeline, "run", held)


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
def test_same_weights_and_path_whether_background_plans_finish_first_or_not():
    runs = []
    for arrange in (_plans_finish_first, _learn_comes_first):
        with pytest.MonkeyPatch.context() as mp:
            arrange(mp)
            with Session(SCENE) as s:
                runs.append(_script(s))
    early, late = runs
    for key in ("first", "box", "goal", "redo"):
        _same_rows(early[key], late[key])
    assert early["box"][0].requests > 1  # the box made the script learn
    for mine, theirs in zip(early["weights"], late["weights"], strict=True):
        assert np.array_equal(mine[0], theirs[0]) and np.array_equal(mine[1], theirs[1])
    assert len(early["weights"][0][0]) > 0
    assert np.array_equal(early["path"], late["path"])
    assert np.array_equal(early["joints"], late["joints"])


def test_background_plans_never_commit_weights():
    with Session(SCENE) as s:
        assert s.wait(300) and s.snapshot().result is not None
        s.add_obstacle(*BOX_ON_PATH)
        assert s.wait(300) and s.snapshot().result is not None
        assert s.snapshot().result.stats.requests > 1  # it did learn inside the iteration ...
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
        release.wait(60)
        return run(self, job, *args, **kwargs)

    with Session(SCENE, autoplan=False) as s:
        s.add_obstacle(*BOX_ON_PATH)
        monkeypatch.setattr(pipeline.Pipeline, "run", held)
        s.learn(5, wait=False)
        assert started.wait(60)
        s.plan()  # replaces the learning run while its first iteration is under way
        release.set()
        assert s.wait(300)
        assert len(s.position_weights) == 0 and len(s.action_weights) == 0
        assert s.snapshot().result is not None and s.snapshot().history[-1].requests > 1


class _SlowMachine:
    """A stand-in for the `time` module the termination condition reads, and a checker wrapper
    that makes every validity check sleep a little and move that clock on by `step_s`: the
    planner thread of a machine about a thousand times slower than this one."""

    def __init__(self, step_s: float) -> None:
        self.offset, self.step_s, self.checks = 0.0, step_s, 0

    def perf_counter(self) -> float:
        return time.perf_counter() + self.offset

    def delay(self) -> None:
        time.sleep(0.0005)
        self.checks += 1
        self.offset += self.step_s

    def wrap(self, checker):
        machine = self

        class Delayed:
            def check(self, *args, **kwargs):
                machine.delay()
                return checker.check(*args, **kwargs)

            def check_crawl(self, *args, **kwargs):
                machine.delay()
                return checker.check_crawl(*args, **kwargs)

            def __getattr__(self, name):
                return getattr(checker, name)

        return Delayed()


def _learn_once(**kwargs) -> tuple:
    with Session(SCENE, autoplan=False, **kwargs) as s:
        s.add_obstacle(*BOX_ON_PATH)
        rows = s.learn(10).iterations
        snap = s.snapshot()
        path = np.array([st.position for st in snap.result.states])
        return rows, snap.position_weights, snap.action_weights, path


def test_a_delayed_planner_thread_gets_the_same_path_and_weights(monkeypatch):
    """Iterations are bounded by work (states, requests), not by the clock: the default
    session gives the identical result when its planner thread is slowed down."""
    from hyperguider.planning import problem, world

    quiet = _learn_once()
    machine = _SlowMachine(step_s=1.0)
    build = world.validity_checker
    monkeypatch.setattr(world, "validity_checker", lambda *a: machine.wrap(build(*a)))
    monkeypatch.setattr(problem, "time", machine)
    slow = _learn_once()
    # The checks ran through the wrapper, for far longer than any wall-clock budget of the
    # old default (20 s an iteration) would have let them.
    assert machine.checks > 100 and machine.offset > 100.0
    _same_rows(quiet[0], slow[0])
    assert all(it.stop_reason == "reached" for it in slow[0]) and quiet[0][0].requests > 1
    for mine, theirs in zip(quiet[1:3], slow[1:3], strict=True):
        assert np.array_equal(mine[0], theirs[0]) and np.array_equal(mine[1], theirs[1])
    assert np.array_equal(quiet[3], slow[3])
