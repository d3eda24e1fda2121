"""The contracts between core and front ends are typed values, not texts to parse."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hyperguider.errors import SessionError
from hyperguider.planning.reasons import Reason
from hyperguider.planning.validity import Verdict
from hyperguider.session import Edit, EditKind


@pytest.fixture(scope="module")
def tiny_toml(tmp_path_factory):
    from _kill_harness import TINY_TOML

    path = tmp_path_factory.mktemp("scene") / "tiny.toml"
    path.write_text(TINY_TOML)
    return path


def test_a_verdict_reason_is_a_reason_that_still_reads_as_its_text():
    v = Verdict(None, "collision")
    assert v.reason is Reason.COLLISION
    assert v.reason == "collision" and f"{v.reason}" == "collision"
    assert json.dumps({"reason": v.reason}) == '{"reason": "collision"}'
    assert Verdict(np.zeros(12)).reason is Reason.VALID


def test_an_unknown_verdict_reason_is_refused_where_it_enters():
    with pytest.raises(ValueError, match="collison"):
        Verdict(None, "collison")


def test_an_edit_record_keeps_the_journal_text_and_the_session_id():
    move = Edit(EditKind.MOVE_OBSTACLE, obstacle=3)
    assert move.text == "move_obstacle 3" and move.obstacle == 3
    assert Edit(EditKind.ADD_OBSTACLE, obstacle=4).text == "add_obstacle"  # as journals say
    assert Edit(EditKind.REMOVE_WAYPOINT, waypoint=2).text == "remove_waypoint 2"
    assert Edit("undo").kind is EditKind.UNDO
    assert Edit(EditKind.RESET_WEIGHTS).changes_weights
    assert not move.changes_weights
    with pytest.raises(ValueError):
        Edit("move_obstacle 3")  # the text is no longer parsed anywhere


class _Node:
    """Stands in for a viser scene node: the layer only sets `visible` and reads `name`."""

    def __init__(self, name: str) -> None:
        self.name, self.visible, self.removed = name, True, False

    def remove(self) -> None:
        self.removed = True


def test_a_layer_toggle_hides_the_parts_declared_for_it_not_names_that_start_alike():
    from hyperguider.app._layer import Layer
    from hyperguider.app._path_layer import PathLayer

    layer = PathLayer(None)
    nodes = {k: _Node(f"/path/{k}") for k in ("global", "global_replans", "preview", "local_line")}
    for key, node in nodes.items():
        layer._put(key, node)
    layer.set_visible(Layer.GLOBAL, False)
    assert not nodes["global"].visible and not nodes["global_replans"].visible
    assert nodes["preview"].visible and nodes["local_line"].visible  # no toggle / another one
    assert layer.show[Layer.GLOBAL] is False and layer.show["global"] is False
    with pytest.raises(KeyError, match="global_line"):
        layer._put("global_line", _Node("/path/global_line"))  # undeclared: refused


def test_a_gizmo_key_names_the_session_id_and_refuses_a_malformed_one():
    from hyperguider.app._gizmo_key import GOAL, GizmoKey, Handle

    key = GizmoKey.obstacle(3)
    assert key.handle is Handle.OBSTACLE and key.id == 3 and str(key) == "obstacle:3"
    assert key == GizmoKey(Handle.OBSTACLE, 3) and key != GizmoKey.waypoint(3)
    assert GOAL.id is None and str(GOAL) == "goal"
    with pytest.raises(ValueError):
        GizmoKey(Handle.OBSTACLE)  # an obstacle gizmo without the obstacle's id
    with pytest.raises(ValueError):
        GizmoKey(Handle.GOAL, 1)


def test_a_journal_text_reads_back_as_the_edit_that_wrote_it():
    """Journal replay rebuilds the typed `Edit` from the record's text (`Edit.text`)."""
    from hyperguider.session.edits import Edit, EditKind

    for edit in (
        Edit(EditKind.SET_GOAL),
        Edit(EditKind.ADD_OBSTACLE),
        Edit(EditKind.MOVE_OBSTACLE, obstacle=3),
        Edit(EditKind.REMOVE_WAYPOINT, waypoint=7),
        Edit(EditKind.CLEAR_OBSTACLES),
    ):
        assert Edit.from_text(edit.text) == edit
    for bad in ("edit", "set_goal 3", "move_obstacle x", ""):
        with pytest.raises(ValueError):
            Edit.from_text(bad)


def test_a_termination_condition_names_why_it_stops():
    from hyperguider.planning.problem import TerminationCondition
    from hyperguider.planning.reasons import Stop, StopReason

    term = TerminationCondition(max_states=40, max_requests=3)
    assert term.check(10, 10, 1) is None and term.may_request(2) is None
    stop = term.check(40, 12, 1)
    assert isinstance(stop, Stop) and stop.reason is StopReason.MAX_STATES
    assert "max_states" in str(stop) and stop.reason == "max_states"  # the sentence, the name
    assert term.may_request(3).reason is StopReason.MAX_REQUESTS


def test_an_iteration_cut_short_says_why_by_name_to_the_events_and_the_xr_row(tiny_toml):
    from hyperguider import Session
    from hyperguider.planning.local_planner import LocalPlannerParams
    from hyperguider.planning.reasons import LearningStop, StopReason
    from hyperguider.session import IterationFinished, LearningFinished, PlanningFailed
    from hyperguider.xr import payloads

    events: list = []
    params = LocalPlannerParams(max_states=12, time_budget_s=None)
    with Session(str(tiny_toml), autoplan=False, params=params) as s:
        s.subscribe(events.append)
        result = s.learn(2)
    it = result.iterations[-1]
    assert not it.reached_goal and it.stop_reason is StopReason.MAX_STATES
    assert "max_states" in it.partial_reason  # the operator's sentence is kept beside it
    assert result.stop is LearningStop.ITERATIONS and not result.converged
    finished = [e for e in events if isinstance(e, IterationFinished)]
    assert finished and all(e.stats.stop_reason is StopReason.MAX_STATES for e in finished)
    (done,) = [e for e in events if isinstance(e, LearningFinished)]
    assert done.stop is LearningStop.ITERATIONS
    failed = [e for e in events if isinstance(e, PlanningFailed)]
    assert failed and failed[-1].kind == "PartialPath"
    assert failed[-1].stop is StopReason.MAX_STATES
    row = payloads._row(it)
    assert row is not None and row.stop_reason is StopReason.MAX_STATES
    assert result.to_dict()["iterations"][-1]["stop_reason"] == "max_states"
    assert json.loads(json.dumps(result.to_dict()))["stop"] == "iterations"


def test_a_converged_run_says_so_by_name(tiny_toml):
    from hyperguider import Session
    from hyperguider.planning.reasons import LearningStop, StopReason
    from hyperguider.session import LearningFinished

    events: list = []
    with Session(str(tiny_toml), autoplan=False) as s:
        s.subscribe(events.append)
        result = s.learn(6)
    assert result.converged and result.stop is LearningStop.CONVERGED
    assert result.iterations[-1].stop_reason is StopReason.REACHED
    assert [e.stop for e in events if isinstance(e, LearningFinished)] == [LearningStop.CONVERGED]


def test_the_old_session_methods_moved_to_the_edits_group_warn_and_still_work(tiny_toml):
    from hyperguider import Session

    with Session(str(tiny_toml), autoplan=False) as s:
        assert s.edits.detach_journal() is None
        with pytest.warns(DeprecationWarning, match="Session.edits.detach_journal"):
            assert s.detach_journal() is None
        down = ((0.0, 0.0, 2.0), (0.0, 0.0, -1.0))
        with pytest.warns(DeprecationWarning, match="Session.model.scene_hit"):
            assert np.array_equal(s.scene_hit(*down), s.model.scene_hit(*down))
        with pytest.warns(DeprecationWarning, match="Session.model.ground_below"):
            assert s.ground_below((0.0, 0.0)) == s.model.ground_below((0.0, 0.0))
        with pytest.warns(DeprecationWarning, match="Session.edits.refuse"):
            s.refuse_edits("shutting down")
        with pytest.raises(SessionError, match="shutting down"):
            s.add_obstacle([0.0, 0.0, 0.1], [0.2, 0.2, 0.2])


def test_status_and_result_are_read_from_the_snapshot_and_the_old_names_warn(tiny_toml):
    from hyperguider import Session

    with Session(str(tiny_toml), autoplan=False) as s:
        s.plan()
        assert s.wait(300)
        snap = s.snapshot()
        assert snap.result is not None and snap.result.version == snap.state.version
        with pytest.warns(DeprecationWarning, match=r"Session.snapshot\(\).result"):
            assert s.result is snap.result
        with pytest.warns(DeprecationWarning, match=r"Session.snapshot\(\).status"):
            assert s.status == (snap.status, snap.detail)


class _Recorder:
    """Stands in for a Session: records the edits an edit layer sends."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def set_goal(self, position, yaw, *, preview: bool) -> None:
        self.calls.append(("set_goal", tuple(position), preview))


def test_the_edit_layer_works_on_what_it_is_handed_not_on_the_app():
    from hyperguider.app._edit_layer import EditHooks, EditLayer
    from hyperguider.app._gizmo_key import GOAL

    session, done, failed, redraws = _Recorder(), [], [], []
    hooks = EditHooks(
        session=lambda: session,
        edit_done=lambda: done.append(1),
        edit_failed=failed.append,
        redraw=redraws.append,
    )
    layer = EditLayer(None, hooks)
    try:
        layer.drag(GOAL, (1.0, 0.5, 0.3), (1.0, 0.0, 0.0, 0.0), "end")
        assert layer.flush(10) and not layer.busy()
        assert session.calls == [("set_goal", (1.0, 0.5, 0.3), False)] and done == [1]
        layer.drag(GOAL, (float("nan"), 0.0, 0.3), (1.0, 0.0, 0.0, 0.0), "end")
        assert layer.flush(10)
        assert len(failed) == 1 and failed[0].startswith("goal") and redraws
    finally:
        layer.close()


def test_the_session_switcher_works_on_what_it_is_handed_not_on_the_app():
    from hyperguider.app._switch import SessionSwitcher

    class Current:
        class scene:  # noqa: N801 (stands in for a Scene)
            name = "stairs10"

        def close(self) -> None:
            raise AssertionError("a failed switch keeps the old session")

    installed, errors, redraws = [], [], []
    switcher = SessionSwitcher(lambda: Current(), installed.append, errors.append, redraws.append)
    switcher.switch("no-such-scene", wait=True)
    assert not installed and len(errors) == 1 and "no-such-scene" in errors[0]
    assert not switcher.switching and len(redraws) == 2  # on, then off again


class _Visible:
    """Stands in for a drawn layer: records the visibility it is given."""

    def __init__(self) -> None:
        self.shown: list[tuple] = []
        self.selected = None

    def set_visible(self, *args) -> None:
        self.shown.append(args)


class _Boxes:
    """Stands in for a Session: records boxes and goals, hits the ground plane at z = 0."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        model = type("Model", (), {})()
        model.scene_hit = lambda o, d: np.asarray(o) + d * (-o[2] / d[2])
        model.ground_below = lambda xy: 0.0
        self.model = model
        self.robot = type("Robot", (), {"standing_height": 0.4})()

    def add_obstacle(self, center, size, yaw) -> int:
        self.calls.append(("add_obstacle", tuple(center), tuple(size), yaw))
        return 7

    def set_goal(self, position) -> None:
        self.calls.append(("set_goal", tuple(position)))

    def snapshot(self):
        return type("Snapshot", (), {"standable": None})()


def test_the_operator_actions_work_on_what_they_are_handed_not_on_the_app():
    import threading

    from hyperguider.app._actions import ActionLayers, OperatorActions

    session, redraws, notices = _Boxes(), [], []
    layers = ActionLayers(_Visible(), _Visible(), _Visible(), _Visible(), _Visible())
    actions = OperatorActions(
        lambda: session,
        layers,
        redraws.append,
        lambda title, body, **kw: notices.append(title),
        threading.Lock,
    )
    assert actions.add_box(center=(1.0, 0.0, 0.2)) == 7 and layers.edit.selected == 7
    assert session.calls == [("add_obstacle", (1.0, 0.0, 0.2), (0.3, 0.3, 0.3), 0.0)]
    assert notices == ["Box added"]
    actions.set_layer("robot", False)
    actions.set_layer("voxels", True)
    assert layers.robot.shown == [(False,)] and len(layers.map.shown) == 1 and redraws
    with pytest.raises(SessionError, match="unknown layer"):
        actions.set_layer("no-such-layer", True)


def test_the_click_tools_work_on_a_host_with_only_what_they_need():
    from hyperguider.app._click_tools import ClickTools
    from hyperguider.app._hosts import ClickHost

    session, cleared = _Boxes(), []

    class Host:  # the ClickHost members and nothing else of the app
        server = None
        session = None

        def guard(self, what, fn):
            return fn

        def add_box(self, center=None, size=(0.3, 0.3, 0.3), yaw=0.0, *, client=None) -> int:
            return session.add_obstacle(center, size, yaw)

        def add_waypoint(self, position=None) -> int:
            raise AssertionError("no waypoint placed here")

        def clear_edit_error(self) -> None:
            cleared.append(1)

    host = Host()
    host.session = session
    assert isinstance(host, ClickHost)
    pick = type("Pick", (), {"value": "none", "on_update": lambda self, fn: None})()
    inputs = type("Inputs", (), {"dropdown": lambda self, *a: pick})()
    tools = ClickTools(host, inputs)
    pos = tools.place((1.0, 2.0, 3.0), (0.0, 0.0, -1.0), "goal")
    assert np.allclose(pos, (1.0, 2.0, 0.4)) and session.calls[-1][0] == "set_goal"
    assert tools.place((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), "box") == 7
    assert tools.placed == 2 and cleared == [1, 1]
    with pytest.raises(SessionError, match="no click tool"):
        tools.place((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), "none")
