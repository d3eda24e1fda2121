"""Positional and action weight maps and their file format (hyperguider.mapping.weights)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from hyperguider.errors import MapError, SceneError
from hyperguider.mapping import (
    NO_TERRAIN,
    WEIGHTS_VERSION,
    ActionWeights,
    PositionWeights,
    load_weights,
    save_weights,
    terrain_prior,
)


def _maps() -> tuple[PositionWeights, ActionWeights]:
    pos, act = PositionWeights(), ActionWeights()
    pos.add((1, 2, 3), 0.5)
    pos.add((1, 2, 3), 0.25)
    pos.add((4, 0, 2), 2.0)
    act.add(((1, 2, 3), 25), 1.5)
    act.add((1, 2, 3, 0), 0.1)
    act.add((1, 2, 3, 0), 0.2)
    return pos, act


def test_accumulate_get_set_len_total() -> None:
    pos, act = _maps()
    assert pos.get((1, 2, 3)) == 0.75 and pos.get((9, 9, 9)) == 0.0
    assert pos.get((9, 9, 9), default=-1.0) == -1.0
    assert len(pos) == 2 and pos.total() == 2.75
    assert act.get(((1, 2, 3), 0)) == pytest.approx(0.3) and act.get((1, 2, 3, 25)) == 1.5
    assert len(act) == 2
    pos.set((1, 2, 3), 0.0)  # zero weights are not stored
    assert len(pos) == 1 and (1, 2, 3) not in pos
    pos.set((np.int64(4), np.int32(0), 2), 3.0)  # numpy ints are the same key
    assert pos.get((4, 0, 2)) == 3.0 and len(pos) == 1
    assert dict(pos.items()) == {(4, 0, 2): 3.0} and list(pos) == [(4, 0, 2)]
    assert pos.add((4, 0, 2), -3.0) == 0.0 and len(pos) == 0


def test_reset_and_copy_are_independent() -> None:
    pos, act = _maps()
    pos2, act2 = pos.copy(), act.copy()
    assert pos2 == pos and act2 == act
    pos.reset()
    act.add((0, 0, 0, 5), 1.0)
    assert len(pos) == 0 and pos.total() == 0.0
    assert len(pos2) == 2 and len(act2) == 2 and len(act) == 3


def test_arrays_round_trip_sorted_and_typed() -> None:
    pos, act = _maps()
    keys, values = pos.to_arrays()
    assert keys.dtype == np.int32 and keys.shape == (2, 3) and values.dtype == np.float64
    assert keys.tolist() == [[1, 2, 3], [4, 0, 2]]
    assert PositionWeights.from_arrays(keys, values) == pos
    akeys, avalues = act.to_arrays()
    assert akeys.shape == (2, 4) and akeys.tolist() == [[1, 2, 3, 0], [1, 2, 3, 25]]
    assert ActionWeights.from_arrays(akeys, avalues) == act
    empty_keys, empty_values = PositionWeights().to_arrays()
    assert empty_keys.shape == (0, 3) and empty_values.shape == (0,)
    dup = PositionWeights.from_arrays(np.array([[1, 1, 1], [1, 1, 1]]), np.array([1.0, 2.0]))
    assert dup.get((1, 1, 1)) == 3.0
    dense = pos.to_dense((5, 3, 4))
    assert dense[1, 2, 3] == 0.75 and dense[4, 0, 2] == 2.0 and dense.sum() == 2.75


def test_bad_keys_and_weights_raise() -> None:
    pos, act = PositionWeights(), ActionWeights()
    with pytest.raises(MapError, match="0..25"):
        act.add((0, 0, 0, 26), 1.0)
    with pytest.raises(MapError, match="action key"):
        act.add((0, 0), 1.0)
    with pytest.raises(MapError, match="position key"):
        pos.add((0, 0), 1.0)
    with pytest.raises(MapError, match="finite"):
        pos.add((0, 0, 0), float("nan"))
    with pytest.raises(MapError, match="negative"):
        pos.add((0, 0, 0), -1.0)
    with pytest.raises(MapError, match=r"\(N, 3\)"):
        PositionWeights.from_arrays(np.zeros((2, 4), int), np.zeros(2))
    assert len(pos) == 0


def test_save_load_round_trip(tmp_path: Path) -> None:
    pos, act = _maps()
    path = tmp_path / "learned.weights"
    meta = {"scene": "apartment", "voxel_size": 0.05, "iterations": 7}
    save_weights(path, pos, act, meta=meta)
    assert path.exists() and [p.name for p in tmp_path.iterdir()] == ["learned.weights"]
    pos2, act2, meta2 = load_weights(path)
    assert pos2 == pos and act2 == act and meta2 == meta
    with np.load(path, allow_pickle=False) as z:
        assert int(z["version"]) == WEIGHTS_VERSION and str(z["format"]) == "hyperguider-weights"
    save_weights(path, PositionWeights(), ActionWeights(), meta={})  # overwrite, empty maps
    pos3, act3, meta3 = load_weights(path)
    assert len(pos3) == 0 and len(act3) == 0 and meta3 == {}
    with pytest.raises(MapError, match="JSON"):
        save_weights(path, pos, act, meta={"bad": object()})
    assert load_weights(path)[2] == {}  # a failed save leaves the old file


def _rewrite(path: Path, **changes: np.ndarray) -> None:
    with np.load(path, allow_pickle=False) as z:
        arrays = {name: z[name] for name in z.files}
    arrays.update(changes)
    for name in [n for n, v in changes.items() if v is None]:
        del arrays[name]
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


@pytest.mark.parametrize(
    "damage, message",
    [
        ("truncate", "not a usable weights file"),
        ("garbage", "not a usable weights file"),
        ("future", "version 2"),
        ("format", "format field"),
        ("missing", "missing fields"),
        ("bad_action", "0..25"),
        ("pickle", "not a usable weights file"),
    ],
)
def test_damaged_files_raise_session_error_naming_the_file(
    tmp_path: Path, damage: str, message: str
) -> None:
    path = tmp_path / "w.npz"
    pos, act = _maps()
    save_weights(path, pos, act, meta={"scene": "x"})
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a zip file at all" * 10)
    elif damage == "future":
        _rewrite(path, version=np.array(WEIGHTS_VERSION + 1))
    elif damage == "format":
        _rewrite(path, format=np.array("something-else"))
    elif damage == "missing":
        _rewrite(path, action_values=None)
    elif damage == "bad_action":
        _rewrite(path, action_keys=np.array([[1, 2, 3, 30], [1, 2, 3, 0]], np.int32))
    elif damage == "pickle":
        _rewrite(path, meta=np.array([{"a": 1}], dtype=object))
    with pytest.raises(MapError, match=message) as info:
        load_weights(path)
    assert str(path) in str(info.value)


def test_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="nope.npz"):
        load_weights(tmp_path / "nope.npz")


def test_terrain_prior_costs_standable_cells_by_terrain() -> None:
    standable = np.zeros((4, 3, 6), bool)
    standable[:, :, 2] = True
    standable[0, 0, 5] = True
    ids = np.full(standable.shape, NO_TERRAIN, np.uint8)
    ids[:2, :, 2] = 0  # floor, cost 0
    ids[2:, :, 2] = 1  # gravel
    ids[0, 0, 5] = 2  # grass
    ids[3, 2, 4] = 1  # not standable: no weight
    prior = terrain_prior(standable, ids, np.array([0.0, 0.5, 2.0]))
    assert len(prior) == 2 * 3 + 1
    assert prior.get((2, 1, 2)) == 0.5 and prior.get((0, 0, 5)) == 2.0
    assert prior.get((0, 1, 2)) == 0.0 and prior.get((3, 2, 4)) == 0.0
    assert prior.total() == pytest.approx(6 * 0.5 + 2.0)
    with pytest.raises(SceneError, match="terrain id 2 has no cost"):
        terrain_prior(standable, ids, np.array([0.0, 0.5]))
    with pytest.raises(SceneError, match="finite costs"):
        terrain_prior(standable, ids, np.array([0.0, -1.0, 1.0]))
