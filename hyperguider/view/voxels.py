"""What the voxel map looks like: the cells worth drawing and their terrain colours.

The desktop app and the XR client draw the same cells in the same colours from these."""

from __future__ import annotations

import numpy as np

from ..mapping import NO_TERRAIN

UNKNOWN_COLOR = (150, 150, 150)
"""A cell whose terrain has no class (or no colour): neutral grey."""


def surface_cells(occupied: np.ndarray) -> np.ndarray:
    """(N, 3) indices of occupied cells with at least one free face neighbour (the visible ones)."""
    occ = np.asarray(occupied, dtype=bool)
    pad = np.pad(occ, 1, constant_values=False)
    inner = np.ones_like(occ)
    c = pad[1:-1, 1:-1, 1:-1]
    for axis in range(3):
        for shift in (-1, 1):
            inner &= np.roll(pad, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    return np.argwhere(c & ~inner)


def voxel_palette(scene) -> np.ndarray:
    """(256, 3) uint8: row i is the colour of terrain id i (the scene's `terrain_names()` order;
    every other id, `NO_TERRAIN` included, grey)."""
    names = scene.terrain_names()
    rows = [scene.terrains[n].color for n in names]
    return np.array(rows + [UNKNOWN_COLOR] * (256 - len(rows)), dtype=np.uint8)


def voxel_colors(scene, terrain: np.ndarray | None, cells: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 terrain colours of `cells` ((N, 3) indices into the `terrain` id grid,
    None when the map has no terrain classes)."""
    if len(cells) == 0:
        return np.zeros((0, 3), np.uint8)
    ids = terrain[tuple(cells.T)] if terrain is not None else np.full(len(cells), NO_TERRAIN)
    return voxel_palette(scene)[ids].reshape(-1, 3)


__all__ = ["UNKNOWN_COLOR", "surface_cells", "voxel_colors", "voxel_palette"]
