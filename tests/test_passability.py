"""Passability, measured: the narrowest places along a path and what separates two regions
(a gap narrower than the body, too little headroom, a step too high), on synthetic voxel maps
whose sizes are known, with go1's standability at 5 cm."""

from __future__ import annotations

import numpy as np
import pytest

from hyperguider.mapping import GridSpec, Standability, standable_cells
from hyperguider.planning.components import components
from hyperguider.planning.grid_astar import grid_astar
from hyperguider.planning.passability import body_needs, narrowest_passages, profile
from hyperguider.planning.separation import separation

H = 0.05
GO1 = Standability(h_min=0.1667, h_max=0.331, clearance=0.057, body_radius=0.147, rise=0.114)
SPEC = GridSpec((0.0, 0.0, 0.0), H, (80, 40, 20))
START, GOAL = (5, 20, 5), (75, 20, 5)
NEEDS = body_needs(GO1, SPEC, "go1", 0.376)


def floor() -> np.ndarray:
    occ = np.zeros(SPEC.shape, bool)
    occ[:, :, 0] = True  # its top face at z = 0.05
    return occ


def explain(occ: np.ndarray, goal=GOAL):
    standable = standable_cells(occ, SPEC, GO1)
    comp = components(standable, SPEC)
    assert comp.at(START) and comp.at(goal) and comp.at(START) != comp.at(goal)
    return separation(occ, SPEC, GO1, standable, START, goal, NEEDS)


def test_needs_are_the_rules_own_in_whole_voxels():
    # Body disk 0.147 m: 3 cells each side of the trunk's own -> 7 cells; the band's lowest
    # trunk (4 cells over the support) + 1 cell of clearance -> 5; rise 0.114 -> 2 cells.
    assert NEEDS.width == pytest.approx(0.35)
    assert NEEDS.body_width == pytest.approx(0.294)
    assert NEEDS.headroom == pytest.approx(0.25)
    assert NEEDS.step == pytest.approx(0.10)
    assert NEEDS.turn == pytest.approx(np.hypot(0.376, 0.294))


@pytest.mark.parametrize("cells", [9, 12, 17])
def test_a_corridor_measures_its_width_at_its_place(cells):
    occ = floor()
    lo = 20 - cells // 2
    occ[30:50, :lo, :] = True
    occ[30:50, lo + cells :, :] = True
    path = grid_astar(standable_cells(occ, SPEC, GO1), START, GOAL).cells
    passages = narrowest_passages(occ, SPEC, GO1, path, k=2)
    first = passages[0]
    assert abs(first.width - cells * H) <= H, first
    assert 1.5 - H <= first.position[0] <= 2.5 + H  # inside the corridor, x 1.5..2.5
    assert first.headroom == np.inf and first.step == 0.0
    # Out in the room the width is the room's, 2 m between the map's edges.
    prof = profile(occ, SPEC, GO1, path)
    assert np.all(prof.width[prof.points[:, 0] < 1.0] > 1.6)


def test_a_doorway_narrower_than_the_body_is_the_gap_at_the_door():
    occ = floor()
    occ[40:42, :, 1:] = True
    occ[40:42, 10:15, 1:] = False  # a 0.25 m door, y 0.50..0.75 at x 2.00..2.10
    sep = explain(occ)
    assert sep.cause == "width", sep.text
    assert abs(sep.measured - 0.25) <= H and sep.needed == pytest.approx(0.35)
    x, y, _ = sep.position
    assert 1.9 <= x <= 2.2 and 0.5 <= y <= 0.75, sep.position
    assert sep.text.startswith("the gap at (") and "wide where go1 needs 0.35 m" in sep.text


def test_a_step_too_high_is_the_step():
    occ = floor()
    occ[40:, :, 1:5] = True  # a 0.20 m platform from x = 2.0
    sep = explain(occ, goal=(75, 20, 9))
    assert sep.cause == "step", sep.text
    assert sep.measured == pytest.approx(0.20) and sep.needed == pytest.approx(0.10)
    assert 1.8 <= sep.position[0] <= 2.2
    assert "high where go1 climbs at most 0.10 m" in sep.text


def test_a_low_beam_is_the_headroom():
    occ = floor()
    occ[35:45, :10, :] = True
    occ[35:45, 30:, :] = True  # a 1.0 m wide corridor
    occ[38:42, :, 4:] = True  # closed above 0.20 m over its middle: 0.15 m free
    sep = explain(occ)
    assert sep.cause == "headroom", sep.text
    assert sep.measured == pytest.approx(0.15) and sep.needed == pytest.approx(0.25)
    assert 1.9 <= sep.position[0] <= 2.1
    assert "0.15 m of headroom where go1 needs 0.25 m" in sep.text


def test_a_closed_wall_is_not_blamed_on_one_criterion():
    occ = floor()
    occ[40:42, :, 1:] = True  # a wall 0.95 m high with no door
    sep = explain(occ)
    # Higher than the step relaxation's stretched legs reach: no one criterion opens it.
    assert sep.cause == "closed" and sep.position is None, sep.text
    assert "no single relaxation of width, headroom or step joins them for go1" in sep.text


def test_scene_info_prints_the_narrowest_passage_at_the_door(capsys):
    from hyperguider.cli import main

    assert main(["scene-info", "scenes/doorway.toml"]) == 0
    out = capsys.readouterr().out
    assert "passability  (go1 needs 0.35 m of width" in out
    lines = out.split("narrowest places along the start→goal path:\n")[1].splitlines()
    # The doorway (0.45 m, y 0.375..0.825 at x = 0; 0.40 m of free voxels) comes first.
    x, y = (float(v) for v in lines[0].split("(")[1].split(",")[:2])
    width = float(lines[0].split(": ")[1].split(" m wide")[0])
    assert abs(x) <= 0.15 and 0.375 <= y <= 0.825 and abs(width - 0.45) <= H + 1e-9, lines[0]


def test_solo12_is_shut_out_by_the_doorways_width_and_the_error_says_so():
    # solo12 is the smaller robot, but its legs stand wider: a body disk of 0.183 m against
    # go1's 0.147 m, 9 voxels (0.45 m) of free width at 5 cm against 7.
    from hyperguider.errors import NoPathError
    from hyperguider.planning.world import PlanningWorld
    from hyperguider.robot import load_robot
    from hyperguider.scene import load_scene

    scene = load_scene("scenes/doorway.toml")
    world = PlanningWorld(scene, load_robot("solo12"))
    with pytest.raises(NoPathError) as info:
        world.plan_global(scene.start, scene.goal)
    text = str(info.value)
    assert "cannot be reached from start" in text
    clause = text.split("what separates them: ")[1]
    assert clause.startswith("the gap at (0.0") and "where solo12 needs 0.45 m" in clause, text
    width = float(clause.split(" is ")[1].split(" m wide")[0])
    assert abs(width - 0.45) <= H + 1e-9


def test_a_gap_whose_chord_reads_wide_enough_is_not_told_as_wide_enough():
    # The chord through one cell can miss the throat's own by up to about a voxel: the
    # clause then must not read "0.36 m wide where go1 needs 0.35 m".
    from hyperguider.planning.separation import _clause

    p = np.array([2.0, 0.6, 0.3])
    short = _clause("width", p, 0.30, NEEDS)
    assert short.startswith("the gap at (2.00, 0.60) m is 0.30 m wide where go1 needs 0.35 m")
    wide = _clause("width", p, 0.36, NEEDS)
    assert "is about 0.36 m wide across, but its voxels leave go1 less than the 0.35 m" in wide
