"""The 26 neighbour moves of the global planner, in one fixed order shared by A* and the
action weight map (an action weight is keyed by the cell a move starts from and its index here)."""

from __future__ import annotations

import itertools

import numpy as np

ACTIONS: np.ndarray = np.array(
    [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], dtype=np.int64
)
"""(26, 3) int array of moves (di, dj, dk), in lexicographic order."""
ACTIONS.setflags(write=False)

ACTION_LENGTHS: np.ndarray = np.linalg.norm(ACTIONS, axis=1)
"""‖a‖ of each move in voxels: 1, √2 or √3."""
ACTION_LENGTHS.setflags(write=False)

_INDEX = {tuple(int(v) for v in d): i for i, d in enumerate(ACTIONS)}


def action_index(delta: tuple[int, int, int] | np.ndarray) -> int:
    """Index into ACTIONS of a neighbour move; raises ValueError for anything else."""
    key = tuple(int(v) for v in np.asarray(delta).reshape(-1))
    try:
        return _INDEX[key]
    except KeyError:
        raise ValueError(f"{key} is not one of the 26 neighbour moves") from None
