"""Learning that cannot stall (issue 21): a failure that repeats at one passage and teaches
nothing escalates (weights spread over the passage, the failing heading band blocked, a
longer back-up), and after a bounded number of repeats the passage is declared impassable
with one true line; the verdict reaches the session's events, status, app and XR, and an
operator's edit clears it."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from hyperguider import LocalPlannerParams, Session
from hyperguider.mapping import ActionWeights, PositionWeights, action_index
from hyperguider.mapping.grid import GridSpec
from hyperguider.planning.learning_rule import Failure, LearningRule, Measured
from hyperguider.planning.passability import BodyNeeds, profile
from hyperguider.planning.reasons import StopReason
from hyperguider.planning.validity_motion import Verdict
from hyperguider.session import PassageImpassable, verdict_in_force

NEEDS = BodyNeeds("go1", width=0.35, body_width=0.29, turn=0.48, headroom=0.3, step=0.1)
CLOSE_NORTH_GAP = ((1.6, 1.125, 0.4), (1.0, 0.75, 0.8))
"""A box that shuts the corridor's first barrier's wall gap: only its S-passage is left, 0.46
m wide with two right-angle turns, which go1's body disk fits and its body cannot turn in."""


def _rule(params: LocalPlannerParams, measured: float = 0.40) -> LearningRule:
    spec = GridSpec((0.0, 0.0, 0.0), 0.05, (40, 40, 6))
    probe_calls = []

    def probe(cells, index):
        probe_calls.append(index)
        return Measured(measured, math.inf, 0.0, NEEDS)

    rule = LearningRule(params, spec, (0.15, 0.3, 0.1), probe)
    rule.probe_calls = probe_calls
    return rule


def _failure(cell=(20, 20, 2), previous=(19, 20, 2)) -> Failure:
    path = np.array([(18, 20, 2), previous, cell, (21, 20, 2)])
    verdict = Verdict(None, "knee", legs=(2,))
    return Failure(cell, previous, np.array([0.0, 0.05, 0.0]), verdict, False, path, 2,
                   np.array([3.0, 1.0, 0.1]))  # fmt: skip


def test_a_repeat_that_teaches_nothing_escalates_then_ends_in_a_verdict():
    prm = LocalPlannerParams(escalations=3)
    rule = _rule(prm)
    standable = np.zeros((40, 40, 6), bool)
    standable[:, :, 2] = True
    pos, act = PositionWeights(), ActionWeights()
    first = rule.invalidate(_failure(), standable, pos, act)
    assert first.escalation == 0 and first.stop is None and first.backup == prm.backup
    seen = len(pos)
    answers = [rule.invalidate(_failure(), standable, pos, act) for _ in range(3)]
    assert [a.escalation for a in answers] == [1, 2, 3]
    # Each repeat backs up further than the plain rule ever does.
    assert [a.backup for a in answers] == [prm.max_backup + k for k in (1, 2, 3)]
    # The weights spread over the passage: cells a body width around g_i, not g_i alone.
    assert len(pos) > seen + 20
    assert pos.get((20, 26, 2)) > 0 and pos.get((20, 20, 2)) > pos.get((20, 26, 2))
    # The failing heading band (+x, the move from g_{i-1} into g_i) is blocked into the
    # passage; the opposite direction is not.
    ahead = ((19, 21, 2), action_index((1, -1, 0)))
    back = ((21, 20, 2), action_index((-1, 0, 0)))
    assert act.get(ahead) >= prm.escalation_penalty and act.get(back) == 0
    assert not rule.probe_calls
    last = rule.invalidate(_failure(), standable, pos, act)
    assert last.stop is not None and last.stop.reason is StopReason.IMPASSABLE
    v = last.impassable
    assert v.cause == "turn" and v.measured == pytest.approx(0.40) and v.needed == 0.48
    assert v.text == (
        "no way through at (1.03, 1.03) m: free width 0.40 m where go1 needs 0.48 m to turn (knee)"
    )


def test_a_failure_that_teaches_something_or_moves_on_does_not_escalate():
    rule = _rule(LocalPlannerParams(escalations=1), measured=0.20)
    standable = np.zeros((40, 40, 6), bool)
    standable[:, :, 2] = True
    pos, act = PositionWeights(), ActionWeights()
    # Sliding along an obstacle: every failure a new cell, a new weight: plain learning.
    for x in range(10, 30):
        a = rule.invalidate(_failure((x, 20, 2), (x - 1, 20, 2)), standable, pos, act)
        assert a.escalation == 0 and a.stop is None
    # Far apart: a new place each time.
    for y in (2, 20, 38, 2, 20, 38):
        a = rule.invalidate(_failure((5, y, 2), (4, y, 2)), standable, pos, act)
        assert a.stop is None
    rule.begin()
    rule.invalidate(_failure(), standable, pos, act)
    rule.invalidate(_failure(), standable, pos, act)
    a = rule.invalidate(_failure(), standable, pos, act)
    assert a.impassable is not None and a.impassable.cause == "width"
    assert "free width 0.20 m where go1 needs 0.35 m to pass" in a.impassable.text
    # Off: never a verdict (the weights grow until max_requests).
    off = _rule(LocalPlannerParams(escalations=None))
    assert all(off.invalidate(_failure(), standable, pos, act).stop is None for _ in range(20))


@pytest.fixture(scope="module")
def closed():
    """The corridor with its first barrier's wall gap shut, the goal just past it."""
    with Session("corridor", autoplan=False) as s:
        events = []
        s.subscribe(events.append)
        box = s.add_obstacle(*CLOSE_NORTH_GAP)
        s.set_goal((2.8, 0.0, 0.28))
        result = s.learn(10)
        yield s, result, events, box


def test_the_closed_corridor_gets_a_true_verdict_in_one_iteration(closed):
    s, result, events, _ = closed
    (it,) = result.iterations
    assert it.stop_reason == "impassable" and not it.reached_goal and not result.converged
    # Bounded: the plain rule spends all 400 requests here (max_requests), iteration after
    # iteration.
    assert it.requests < 60 and it.escalations > s.params.escalations
    v = result.impassable
    assert v.cause == "turn"
    assert v.text.startswith(f"no way through at ({v.position[0]:.2f}, {v.position[1]:.2f}) m")
    needs = s.world.needs()
    assert f"free width {v.measured:.2f} m where go1 needs {needs.turn:.2f} m to turn" in v.text
    # True against the map: in the S-passage, narrower than the turn, wide enough for the
    # body disk the global map tests (so only the body could find it out).
    assert 1.2 <= v.position[0] <= 2.0 and abs(v.position[1]) <= 0.4
    cell = s.world.spec.world_to_index(v.position)
    plan = np.asarray(s.snapshot().result.global_plan.cells)
    at = int(np.argmin(np.abs(plan - cell).sum(axis=1)))
    width = profile(s.world.occupied, s.world.spec, s.world.standability, plan).width[at]
    assert needs.width <= width < needs.turn
    assert needs.width <= v.measured < needs.turn
    # The verdict is an event, the session's result, and the status line.
    (ev,) = [e for e in events if isinstance(e, PassageImpassable)]
    assert ev.text == v.text and ev.version == s.state.version
    snap = s.snapshot()
    assert verdict_in_force(snap.result, snap.state.version) is v
    assert snap.status == "error" and v.text in snap.detail
    # XR's status message carries the same line.
    from hyperguider.xr import payloads

    msg = msgspec.json.decode(payloads.status_message(snap))
    assert v.text in msg["detail"]


def test_without_escalation_the_same_passage_only_runs_out_of_requests():
    params = LocalPlannerParams(escalations=None, max_requests=60)
    with Session("corridor", autoplan=False, params=params) as s:
        s.add_obstacle(*CLOSE_NORTH_GAP)
        s.set_goal((2.8, 0.0, 0.28))
        (it,) = s.learn(1).iterations
        assert it.stop_reason == "max_requests" and it.requests == 60


def test_an_edit_clears_the_verdict_and_learning_resumes(closed):
    s, _, _, box = closed
    goal = s.state.goal.xyz
    s.set_goal((goal[0], goal[1] + 0.1, goal[2]))  # the goal moved: the verdict is stale
    snap = s.snapshot()
    assert verdict_in_force(snap.result, snap.state.version) is None
    s.add_waypoint((2.4, 0.3, 0.28))  # a waypoint too
    assert verdict_in_force(s.snapshot().result, s.state.version) is None
    s.remove_obstacle(box)  # the wall gap opens again
    result = s.learn(10)
    assert result.converged and result.impassable is None, result.table()
    snap = s.snapshot()
    assert verdict_in_force(snap.result, snap.state.version) is None


def test_a_passage_that_stalls_iteration_after_iteration_escalates_across_them():
    prm = LocalPlannerParams(escalations=2)
    rule = _rule(prm)
    standable = np.zeros((40, 40, 6), bool)
    standable[:, :, 2] = True
    pos, act = PositionWeights(), ActionWeights()
    # Each iteration fails once at the same place and then gets through (the office's
    # kitchenette-store route did so for 10 iterations, 2 requests each, never converging).
    seen = []
    memory = None
    for _ in range(4):
        rule.begin(memory)
        seen.append(rule.invalidate(_failure(), standable, pos, act))
        memory = rule.memory(reached_goal=True)
    assert [a.escalation for a in seen] == [0, 1, 2, 2]
    # The goal was reached past it: it escalates, but is never declared impassable.
    assert all(a.stop is None for a in seen)
    # Without an iteration that got through, the same repeats end in the verdict.
    rule.begin(None)
    answers = [rule.invalidate(_failure(), standable, pos, act) for _ in range(4)]
    assert answers[-1].impassable is not None
    # A fresh run (no memory) starts the count again.
    rule.begin(None)
    assert rule.invalidate(_failure(), standable, pos, act).escalation == 0


def test_a_passage_the_map_leaves_room_in_is_never_called_impassable():
    # office-scan's meeting door (0.54 m free, go1 needs 0.48 m to turn) stalled an iteration
    # with shank contacts on floor bumps, after two iterations that had reached the goal.
    prm = LocalPlannerParams(escalations=2)
    rule = _rule(prm, measured=0.54)
    standable = np.zeros((40, 40, 6), bool)
    standable[:, :, 2] = True
    pos, act = PositionWeights(), ActionWeights()
    answers = [rule.invalidate(_failure(), standable, pos, act) for _ in range(8)]
    assert [a.escalation for a in answers] == [0, 1, 2, 2, 2, 2, 2, 2]
    assert all(a.stop is None and a.impassable is None for a in answers)
    # A run that reached the goal once calls nothing impassable, wherever it fails later.
    narrow = _rule(prm, measured=0.30)
    narrow.begin(None)
    narrow.invalidate(_failure((5, 5, 2), (4, 5, 2)), standable, pos, act)
    memory = narrow.memory(reached_goal=True)
    narrow.begin(memory)
    later = [narrow.invalidate(_failure(), standable, pos, act) for _ in range(6)]
    assert all(a.impassable is None for a in later)


def test_failures_alternating_between_two_places_escalate_and_end_the_iteration():
    # Two places farther apart than a body width, each failing in turn and teaching nothing
    # new after its first failure: before the per-place counts, each failure reset the other's
    # count and learning never escalated, so the iteration ran on until max_requests.
    prm = LocalPlannerParams(escalations=2)
    rule = _rule(prm, measured=0.54)  # the map leaves room: no verdict, only the cap
    standable = np.zeros((40, 40, 6), bool)
    standable[:, :, 2] = True
    pos, act = PositionWeights(), ActionWeights()
    a, b = _failure((10, 20, 2), (9, 20, 2)), _failure((30, 20, 2), (29, 20, 2))
    answers = [rule.invalidate(f, standable, pos, act) for f in [a, b] * 10]
    assert [x.escalation for x in answers[:6]] == [0, 0, 1, 1, 2, 2]
    stops = [i for i, x in enumerate(answers) if x.stop is not None]
    assert stops, "the alternation was never bounded"
    first = answers[stops[0]]
    assert first.stop.reason is StopReason.STUCK and first.impassable is None
    # The first fruitless alternation is the third failure; the cap counts from there.
    assert stops[0] == 2 + 7 - 1  # 7 = max_alternations(2): both places past 2 escalations, +1
    assert "alternated between (1.53, 1.03) m and (0.53, 1.03) m" in first.stop.detail
    # Where the map confirms a place too narrow, the alternation reaches the verdict instead.
    narrow = _rule(prm, measured=0.40)
    got = [narrow.invalidate(f, standable, pos, act) for f in [a, b] * 10]
    verdicts = [x.impassable for x in got if x.impassable is not None]
    assert verdicts and verdicts[0].cause == "turn"
