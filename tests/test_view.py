"""hyperguider/view/: one meaning of footholds for the viewer, the headset and the exports,
and the voxel colours both front ends draw."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hyperguider.mapping import NO_TERRAIN
from hyperguider.view import foothold_points, footholds, surface_cells, voxel_colors


def _state(feet, swing=-1, on=(True, True, True, True)):
    return SimpleNamespace(feet=np.asarray(feet, float), on_surface=np.asarray(on), swing=swing)


STANCE = [[0.2, 0.1, 0], [0.2, -0.1, 0], [-0.2, 0.1, 0], [-0.2, -0.1, 0]]


def test_footholds_are_touch_downs_in_path_order():
    lifted = [row[:] for row in STANCE]
    lifted[0] = [0.25, 0.1, 0.05]  # leg 0 at its swing apex: no foothold
    moved = [row[:] for row in STANCE]
    moved[0] = [0.3, 0.1, 0.0]
    states = [
        _state(STANCE),
        _state(lifted, swing=0),
        _state(moved),
        _state(moved, on=(True, False, True, True)),  # leg 1 off the ground: nothing new
        _state(STANCE),  # leg 0 steps back to where it stood first: a new foothold
    ]
    got = [(leg, k, tuple(np.round(p, 3))) for leg, k, p in footholds(states)]
    assert got == [
        (0, 0, (0.2, 0.1, 0.0)),
        (1, 0, (0.2, -0.1, 0.0)),
        (2, 0, (-0.2, 0.1, 0.0)),
        (3, 0, (-0.2, -0.1, 0.0)),
        (0, 2, (0.3, 0.1, 0.0)),
        (0, 4, (0.2, 0.1, 0.0)),
    ]
    points, legs = foothold_points(states)  # what the app and the XR client draw
    assert points.shape == (6, 3) and legs.tolist() == [0, 1, 2, 3, 0, 0]
    assert np.allclose(points, [p for _, _, p in footholds(states)])
    empty_points, empty_legs = foothold_points([])
    assert empty_points.shape == (0, 3) and empty_legs.shape == (0,)


def test_surface_cells_and_their_terrain_colours():
    occ = np.zeros((4, 4, 4), bool)
    occ[0:3, 0:3, 0:3] = True  # a 3x3x3 block: all but its centre are on the surface
    cells = surface_cells(occ)
    assert len(cells) == 26 and [1, 1, 1] not in cells.tolist()
    scene = SimpleNamespace(
        terrain_names=lambda: ["wood", "grass"],
        terrains={
            "wood": SimpleNamespace(color=(150, 100, 50)),
            "grass": SimpleNamespace(color=(0, 200, 0)),
        },
    )
    terrain = np.full(occ.shape, NO_TERRAIN, dtype=np.uint8)
    terrain[0] = 1
    colors = voxel_colors(scene, terrain, np.array([[0, 0, 0], [2, 2, 2]]))
    assert colors.tolist() == [[0, 200, 0], [150, 150, 150]]
    assert voxel_colors(scene, None, np.array([[0, 0, 0]])).tolist() == [[150, 150, 150]]
    assert voxel_colors(scene, terrain, np.zeros((0, 3), int)).shape == (0, 3)
