"""The learned weight maps: extra cost per cell (ĥ, the positional map) and per (cell, action)
(f̂, the action map). They are what the planner learns across iterations and sessions, so they
are sparse (only the cells the local planner or the operator touched), accumulate, and
save/load to a small versioned .npz file (format in docs/formats.md).
"""

from __future__ import annotations

import io
import json
import math
import os
import zipfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, Self

import numpy as np

from hyperguider.atomic import atomic_write
from hyperguider.errors import MapError, SceneError
from hyperguider.mapping.voxels import NO_TERRAIN

WEIGHTS_FORMAT = "hyperguider-weights"
"""Value of the `format` field of a weights file."""
WEIGHTS_VERSION = 1
"""Highest weights file version this code reads (and the one it writes)."""
N_ACTIONS = 26

PositionKey = tuple[int, int, int]
ActionKey = tuple[int, int, int, int]


def _weight(w: float) -> float:
    try:
        w = float(w)
    except (TypeError, ValueError):
        raise MapError(f"a weight must be a number, got {w!r}") from None
    if not math.isfinite(w):
        raise MapError(f"a weight must be finite, got {w}")
    return w


class _SparseWeights:
    """A sparse map key → non-negative extra cost; absent keys weigh 0 and are not stored."""

    _width: int

    def __init__(self) -> None:
        self._data: dict[tuple[int, ...], float] = {}

    def _key(self, key: Any) -> tuple[int, ...]:
        raise NotImplementedError

    def _store(self, key: tuple[int, ...], w: float) -> None:
        if w < 0:
            raise MapError(f"weight of {key} would become negative ({w}); weights are costs")
        if w == 0.0:
            self._data.pop(key, None)
        else:
            self._data[key] = w

    def add(self, key: Any, w: float) -> float:
        """Accumulate `w` onto the key's weight; returns the new weight."""
        k = self._key(key)
        value = self._data.get(k, 0.0) + _weight(w)
        self._store(k, value)
        return value

    def set(self, key: Any, w: float) -> None:
        """Replace the key's weight (0 deletes it)."""
        self._store(self._key(key), _weight(w))

    def get(self, key: Any, default: float = 0.0) -> float:
        """The key's weight, `default` when it has none."""
        return self._data.get(self._key(key), default)

    def add_many(self, keys: np.ndarray, values: np.ndarray) -> None:
        """Accumulate many weights at once (duplicate keys add up)."""
        keys, values = self._check_arrays(keys, values)
        for k, v in zip(map(tuple, keys.tolist()), values.tolist(), strict=True):
            self._store(self._key(k), self._data.get(k, 0.0) + v)

    def __len__(self) -> int:
        """Number of keys with a non-zero weight."""
        return len(self._data)

    def __contains__(self, key: Any) -> bool:
        return self._key(key) in self._data

    def __iter__(self) -> Iterator[tuple[int, ...]]:
        return iter(list(self._data))

    def items(self) -> Iterable[tuple[tuple[int, ...], float]]:
        """(key, weight) pairs of the non-zero weights (a snapshot)."""
        return list(self._data.items())

    def reset(self) -> None:
        """Forget every weight."""
        self._data.clear()

    def total(self) -> float:
        """Sum of all weights."""
        return math.fsum(self._data.values())

    def copy(self) -> Self:
        """An independent copy."""
        other = type(self)()
        other._data = dict(self._data)
        return other

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other._data == self._data

    def __repr__(self) -> str:
        return f"{type(self).__name__}({len(self)} weights, total {self.total():g})"

    def to_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(keys (N, width) int32, values (N,) float64), sorted by key."""
        keys = sorted(self._data)
        k = np.array(keys, dtype=np.int32).reshape(len(keys), self._width)
        v = np.array([self._data[key] for key in keys], dtype=np.float64)
        return k, v

    def _check_arrays(self, keys: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        keys = np.asarray(keys)
        values = np.asarray(values)
        if (
            keys.ndim != 2
            or keys.shape[1] != self._width
            or not np.issubdtype(keys.dtype, np.integer)
        ):
            raise MapError(f"keys must be an (N, {self._width}) int array, got {keys.shape}")
        if values.shape != (len(keys),) or not np.all(np.isfinite(values)):
            raise MapError(f"values must be {len(keys)} finite numbers, got {values.shape}")
        return keys.astype(np.int64), values.astype(np.float64)

    @classmethod
    def from_arrays(cls, keys: np.ndarray, values: np.ndarray) -> Self:
        """Build from to_arrays() output (duplicate keys add up)."""
        out = cls()
        out.add_many(keys, values)
        return out


class PositionWeights(_SparseWeights):
    """Extra cost w(q_D) of cell (i, j, k), the ĥ of the paper's heuristic (eq. 1)."""

    _width = 3

    def _key(self, key: Any) -> PositionKey:
        try:
            i, j, k = (int(v) for v in key)
        except (TypeError, ValueError):
            raise MapError(f"a position key is a cell (i, j, k), got {key!r}") from None
        return (i, j, k)

    def to_dense(self, shape: tuple[int, int, int]) -> np.ndarray:
        """(nx, ny, nz) float64 array of the weights (for heatmaps and vectorised lookups);
        weights outside `shape` are dropped."""
        dense = np.zeros(shape, dtype=np.float64)
        keys, values = self.to_arrays()
        inside = np.all((keys >= 0) & (keys < np.asarray(shape)), axis=1)
        dense[tuple(keys[inside].T)] = values[inside]
        return dense


class ActionWeights(_SparseWeights):
    """Extra cost f̂(a, q_D) of taking action index a (into ACTIONS) from cell q_D.

    Keys are (i, j, k, a) or ((i, j, k), a).
    """

    _width = 4

    def _key(self, key: Any) -> ActionKey:
        try:
            if len(key) == 2:
                (i, j, k), a = key
            else:
                i, j, k, a = key
            i, j, k, a = int(i), int(j), int(k), int(a)
        except (TypeError, ValueError):
            raise MapError(
                f"an action key is (i, j, k, action) or ((i, j, k), action), got {key!r}"
            ) from None
        if not 0 <= a < N_ACTIONS:
            raise MapError(f"action index must be in 0..{N_ACTIONS - 1}, got {a}")
        return (i, j, k, a)


def save_weights(
    path: str | os.PathLike[str],
    position: PositionWeights,
    action: ActionWeights,
    *,
    meta: dict[str, Any],
) -> None:
    """Write both weight maps and a JSON-able `meta` dict (scene, voxel size, ...) to `path`.

    Written with the project's one atomic writer (fsynced, renamed), so a crash never leaves half
    a file.
    """
    path = Path(path)
    try:
        meta_json = json.dumps(meta, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise MapError(f"weights meta must be JSON-serialisable: {exc}") from None
    pk, pv = position.to_arrays()
    ak, av = action.to_arrays()
    buffer = io.BytesIO()
    np.savez(
        buffer,
        format=np.array(WEIGHTS_FORMAT),
        version=np.array(WEIGHTS_VERSION, dtype=np.int64),
        position_keys=pk,
        position_values=pv,
        action_keys=ak,
        action_values=av,
        meta=np.array(meta_json),
    )
    atomic_write(path, buffer.getvalue())


def load_weights(
    path: str | os.PathLike[str],
) -> tuple[PositionWeights, ActionWeights, dict[str, Any]]:
    """Read a file written by save_weights; any damage raises MapError naming the file."""
    path = Path(path)

    def bad(why: str) -> MapError:
        return MapError(f"{path}: not a usable weights file ({why})")

    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
    except FileNotFoundError:
        raise MapError(f"{path}: weights file not found") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise bad(f"{type(exc).__name__}: {exc}") from None
    need = ["format", "version", "position_keys", "position_values", "action_keys"]
    need += ["action_values", "meta"]
    missing = [n for n in need if n not in arrays]
    if missing:
        raise bad(f"missing fields {missing}")
    if arrays["format"].shape != () or str(arrays["format"]) != WEIGHTS_FORMAT:
        raise bad(f"format field is {arrays['format']!r}, expected {WEIGHTS_FORMAT!r}")
    version = arrays["version"]
    if version.shape != () or not np.issubdtype(version.dtype, np.integer):
        raise bad("version field is not an integer")
    if int(version) > WEIGHTS_VERSION or int(version) < 1:
        raise bad(f"format version {int(version)}; this HyperGuider reads up to {WEIGHTS_VERSION}")
    try:
        meta = json.loads(str(arrays["meta"]))
        if not isinstance(meta, dict):
            raise ValueError("meta is not an object")
        position = PositionWeights.from_arrays(arrays["position_keys"], arrays["position_values"])
        action = ActionWeights.from_arrays(arrays["action_keys"], arrays["action_values"])
    except (ValueError, MapError) as exc:
        raise bad(str(exc)) from None
    return position, action, meta


def terrain_prior(
    standable: np.ndarray, support_terrain_ids: np.ndarray, costs: np.ndarray
) -> PositionWeights:
    """Positional weights costs[t] on every standable cell supported by terrain t.

    Lets a scene say "prefer the floor to the gravel" before anything is learned; terrains of
    cost 0 and cells with no terrain (255) add nothing.
    """
    return PositionWeights.from_arrays(*terrain_prior_arrays(standable, support_terrain_ids, costs))


def terrain_prior_arrays(
    standable: np.ndarray, support_terrain_ids: np.ndarray, costs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """`terrain_prior` as (keys (N, 3) int32 sorted, values (N,)), what `to_arrays()` of it
    gives, without building the map one key at a time (seconds on a 50 m building)."""
    costs = np.asarray(costs, dtype=np.float64)
    if costs.ndim != 1 or not np.all(np.isfinite(costs)) or np.any(costs < 0):
        raise SceneError(f"terrain costs must be a 1-D array of finite costs >= 0, got {costs}")
    if standable.shape != support_terrain_ids.shape:
        raise SceneError(
            f"standable {standable.shape} and terrain ids {support_terrain_ids.shape} differ"
        )
    ids = np.asarray(support_terrain_ids, dtype=np.uint8)
    used = np.flatnonzero(np.bincount(ids[standable], minlength=256))
    used = used[used != NO_TERRAIN]
    if len(used) and used.max() >= len(costs):
        raise SceneError(f"terrain id {used.max()} has no cost (costs has {len(costs)} entries)")
    lut = np.zeros(256, dtype=np.float64)
    lut[: min(len(costs), NO_TERRAIN)] = costs[:NO_TERRAIN]
    # A bool lookup (one byte a cell), not the float costs (eight).
    cells = np.argwhere(standable & (lut > 0)[ids])
    values = lut[ids[tuple(cells.T)]]
    return cells.astype(np.int32).reshape(-1, 3), values
