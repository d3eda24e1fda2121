"""The world's Model/Data split and atomic edits: front ends read the frozen `Session.model`
and the snapshot's copy of the standable cells, never the planner's live maps; a read-modify-
write edit from one client never loses another client's concurrent change."""

from __future__ import annotations

import dataclasses
import sys
import threading

import numpy as np
import pytest
from _app_scenes import tiny_scene

from hyperguider import Session
from hyperguider.planning import WorldModel
from hyperguider.session import StandableChanged

BOX_CENTER = (0.0, 0.0, 0.1)
"""On the tiny scene's floor, between start and goal: a box here removes standable cells."""


@pytest.fixture(scope="module")
def session():
    with Session(tiny_scene(), autoplan=False) as s:
        yield s


def test_the_model_is_frozen_and_its_arrays_read_only(session):
    model = session.model
    assert isinstance(model, WorldModel)
    assert model is session.world.model  # one model, shared with the planner side
    with pytest.raises(dataclasses.FrozenInstanceError):
        model.spec = None  # type: ignore[misc]
    for arr in (model.grid.occupied, model.grid.terrain, model.standable, model.prior_keys):
        with pytest.raises(ValueError):
            arr.flat[0] = arr.flat[0]
    # Ray and surface queries answer from the model alone.
    hit = session.model.scene_hit((0.0, 0.0, 2.0), (0.0, 0.0, -1.0))
    assert hit is not None and abs(hit[2] - session.model.ground_below((0.0, 0.0))) < 1e-6


def test_a_box_reaches_the_snapshot_not_the_model(session):
    seen: list[StandableChanged] = []
    unsubscribe = session.subscribe(
        lambda ev: seen.append(ev) if isinstance(ev, StandableChanged) else None
    )
    try:
        before = session.snapshot().standable
        base = session.model.standable.copy()
        oid = session.add_obstacle(BOX_CENTER, (0.3, 0.3, 0.3))
        session.plan()  # the planner thread syncs the box into its maps
        assert session.wait(120)
        snap = session.snapshot()
        after = snap.standable
        assert after.version == snap.state.version
        assert after.world_version > before.world_version
        assert after.cells.sum() < before.cells.sum()
        with pytest.raises(ValueError):
            after.cells.flat[0] = True
        assert np.array_equal(session.model.standable, base)  # the model never changes
        assert [e.version for e in seen] == [snap.state.version]
        session.remove_obstacle(oid)
        session.plan()
        assert session.wait(120)
        assert np.array_equal(session.snapshot().standable.cells, before.cells)
    finally:
        unsubscribe()


def test_a_desktop_move_and_an_xr_resize_of_one_box_both_land(session):
    """Two clients edit the same box at once, many rounds: each keeps the other's change (the
    move keeps the size the resize set, the resize the centre the move set)."""
    oid = session.add_obstacle((0.5, 0.5, 0.1), (0.1, 0.1, 0.1))
    rounds = 300
    gate = threading.Barrier(2)
    errors: list[BaseException] = []

    seen: list[tuple[float, float]] = []

    def desktop() -> None:
        for i in range(rounds):
            gate.wait()
            session.move_obstacle(oid, (0.5 + 0.001 * (i + 1), 0.5, 0.1))
            gate.wait()  # both edits of round i are in; the other thread waits for round i+1
            box = session.state.obstacle(oid)
            seen.append((box.center[0], box.size[0]))

    def xr() -> None:
        for i in range(rounds):
            gate.wait()
            session.resize_obstacle(oid, (0.1 + 0.001 * (i + 1), 0.1, 0.1))
            gate.wait()

    def run(fn):
        def target():
            try:
                fn()
            except BaseException as exc:  # reported below
                errors.append(exc)
                gate.abort()

        return threading.Thread(target=target)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter can
    try:
        threads = [run(desktop), run(xr)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(120)
    finally:
        sys.setswitchinterval(old)
    assert not errors, errors
    assert len(seen) == rounds
    lost = [
        i + 1
        for i, got in enumerate(seen)
        if got != pytest.approx((0.5 + 0.001 * (i + 1), 0.1 + 0.001 * (i + 1)))
    ]
    assert not lost, f"{len(lost)} of {rounds} rounds lost an edit (rounds {lost[:10]} ...)"
    session.remove_obstacle(oid)


def test_no_front_end_reads_the_planners_world():
    """app/, xr/, export/, view/, serve.py and the CLI reach the world through `Session.model`
    and `snapshot()` only: no attribute named `world` is read there."""
    import ast
    from pathlib import Path

    import hyperguider

    root = Path(hyperguider.__file__).parent
    files = [root / "serve.py", root / "cli.py"]
    for package in ("app", "xr", "export", "view"):
        files += sorted((root / package).rglob("*.py"))
    readers = [
        f"{path.relative_to(root)}:{node.lineno}"
        for path in files
        for node in ast.walk(ast.parse(path.read_text(), str(path)))
        if isinstance(node, ast.Attribute) and node.attr == "world"
    ]
    assert len(files) > 20 and not readers, readers
