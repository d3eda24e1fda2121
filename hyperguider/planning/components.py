"""Connected regions of the standable map, in the words an operator uses: metres and m².

Two standable cells are connected when the global planner can step between them: the 26
neighbour moves of grid A*, so this is scipy's labelling with a full 3x3x3 structure. Used
to explain an unreachable goal and by scene-info to say whether start and goal share a
region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..mapping.grid import GridSpec


@dataclass(frozen=True)
class Components:
    """The standable map split into connected regions."""

    labels: np.ndarray
    """(nx, ny, nz) int32: 0 where not standable, else the region's number 1..count."""
    count: int
    """Number of regions."""
    cells: np.ndarray
    """(count + 1,) cells per region (index 0: the non-standable cells, unused)."""
    areas: np.ndarray
    """(count + 1,) m² of floor each region covers: its distinct (x, y) columns x voxel²."""

    def at(self, cell) -> int:
        """Region number of a cell (0: not standable or outside the map)."""
        idx = np.asarray(cell, dtype=np.int64)
        if np.any(idx < 0) or np.any(idx >= self.labels.shape):
            return 0
        return int(self.labels[tuple(idx)])

    def by_size(self) -> np.ndarray:
        """Region numbers, the largest floor area first."""
        return np.argsort(-self.areas[1:], kind="stable") + 1


def components(standable: np.ndarray, spec: GridSpec) -> Components:
    """Label the 26-connected regions of `standable` (what grid A* can walk between)."""
    labels, count = ndimage.label(standable, structure=np.ones((3, 3, 3), bool), output=np.int32)
    cells = np.bincount(labels.reshape(-1), minlength=count + 1)
    idx = np.argwhere(labels > 0)
    lab = labels[tuple(idx.T)]
    ny = standable.shape[1]
    # Distinct (region, column) pairs: a region's floor area, not its volume.
    key = np.unique(lab.astype(np.int64) * (standable.shape[0] * ny) + idx[:, 0] * ny + idx[:, 1])
    columns = np.bincount(key // (standable.shape[0] * ny), minlength=count + 1)
    areas = columns * spec.voxel_size**2
    return Components(labels, int(count), cells, areas)


def where(spec: GridSpec, cell) -> str:
    """'(x, y, z) m' of a cell's centre."""
    x, y, z = spec.index_to_world(np.asarray(cell))
    return f"({x:.2f}, {y:.2f}, {z:.2f}) m"


def unreachable_message(
    standable: np.ndarray, spec: GridSpec, start, goal, *, start_name="start", goal_name="goal"
) -> str:
    """Why `goal` cannot be reached from `start`, in metres: the two positions and the floor
    area of the region each sits in."""
    comp = components(standable, spec)
    a, b = comp.at(start), comp.at(goal)

    def size(label: int) -> str:
        return f"{comp.areas[label]:.2f} m² ({comp.cells[label]} cells)"

    return (
        f"{goal_name} at {where(spec, goal)} cannot be reached from {start_name} at "
        f"{where(spec, start)}: the {start_name} stands in a region of {size(a)}, the "
        f"{goal_name} in another of {size(b)}, and no standable path joins them "
        f"({comp.count} separate regions in the map)"
    )


__all__ = ["Components", "components", "unreachable_message", "where"]
