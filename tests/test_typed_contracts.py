"""The contracts between core and front ends are typed values, not texts to parse."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hyperguider.planning.reasons import Reason
from hyperguider.planning.validity import Verdict
from hyperguider.session import Edit, EditKind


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
