"""Issue 21: the global search over (cell, heading) with the body's footprint per heading.

Synthetic grids with a long thin body (0.6 m x 0.2 m) where the standable map's isotropic
disk (0.1 m) passes everywhere, plus stairs10 with go1 through PlanningWorld.
"""

from __future__ import annotations

import numpy as np
import pytest

from hyperguider.errors import NoPathError
from hyperguider.mapping import GridSpec, Standability, standable_cells
from hyperguider.mapping.footprint import BodyShape, heading_footprints
from hyperguider.planning import _heading_kernel as hk
from hyperguider.planning.global_planner import GlobalPlanner
from hyperguider.planning.grid_astar import grid_astar
from hyperguider.planning.heading_astar import BodyBlockedError, heading_astar

H = 0.05
PARAMS = Standability(h_min=0.1, h_max=0.3, clearance=0.05, body_radius=0.1, rise=0.05)
BODY = BodyShape((-0.3, 0.3, -0.1, 0.1), (-0.3, 0.3, -0.08, 0.08), -0.05)
K = 4  # a trunk layer: (4 - 0.5) * 5 cm = 0.175 m above the floor's top


def _room(nx: int = 60, ny: int = 60, nz: int = 10):
    spec = GridSpec((0.0, 0.0, 0.0), H, (nx, ny, nz))
    occ = np.zeros(spec.shape, dtype=bool)
    occ[:, :, 0] = True
    return spec, occ


def _wall(occ: np.ndarray, i0: int, i1: int, j0: int, j1: int) -> None:
    occ[i0:i1, j0:j1, 1:] = True


def _maps(spec, occ):
    # Read-only, as PlanningWorld hands the grid over: numba compiles a kernel once per array
    # type, and a writeable grid would compile every search kernel a second time (~20 s).
    occ.setflags(write=False)
    return standable_cells(occ, spec, PARAMS), heading_footprints(BODY, spec, PARAMS)


def _fits(occ, fp, cell, heading) -> bool:
    i, j, k = cell
    a, b = int(fp.start[heading]), int(fp.start[heading + 1])
    return bool(hk.fits(occ, i, j, k, fp.offsets, a, b, fp.rise_n, fp.above_n, fp.trunk_lo))


def _l_bend(bay: bool):
    """Two 0.4 m corridors, west-east and then south-north, meeting at a corner, with or
    without a 0.8 m square bay there: a sofa-around-the-corner problem for the long body,
    which fits each corridor lengthwise and can turn only in the bay."""
    spec, occ = _room()
    occ[:, :, 1:] = True
    occ[2:32, 20:28, 1:] = False  # west-east arm
    occ[24:32, 20:58, 1:] = False  # south-north arm
    if bay:
        occ[18:34, 14:30, 1:] = False
    std, fp = _maps(spec, occ)
    return spec, occ, std, fp, (10, 24, K), (28, 48, K)


def test_footprint_masks_turn_with_the_heading():
    spec, _ = _room()
    fp = heading_footprints(BODY, spec, PARAMS)
    along_x = fp.cells(0)[:, :2]
    along_y = fp.cells(4)[:, :2]
    assert np.ptp(along_x[:, 0]) > 2 * np.ptp(along_x[:, 1])
    assert np.ptp(along_y[:, 1]) > 2 * np.ptp(along_y[:, 0])
    # A quarter turn maps the mask onto itself rotated: same number of cells.
    assert len(fp.cells(0)) == len(fp.cells(4)) == len(fp.cells(8))


def test_heading_refused_where_the_disk_fits():
    """A 0.3 m corridor along y: the disk and the body along it fit, across it does not."""
    spec, occ = _room()
    _wall(occ, 0, 60, 0, 60)
    occ[10:50, 27:33, 1:] = False  # a corridor along x, 6 cells (0.3 m) wide
    std, fp = _maps(spec, occ)
    cell = (30, 30, K)
    assert std[cell]
    assert _fits(occ, fp, cell, 0) and _fits(occ, fp, cell, 8)
    assert not _fits(occ, fp, cell, 4) and not _fits(occ, fp, cell, 2)


def test_bend_refused_without_a_bay_turned_in_one():
    """The disk passes the bare corner; the body cannot turn there (the search says so) and
    turns in the bay: its headings go from east to north, with the turns in the bay."""
    spec, occ, std, fp, start, goal = _l_bend(bay=False)
    assert grid_astar(std, start, goal).cost > 0  # the disk's search passes
    with pytest.raises(BodyBlockedError, match="no heading"):
        heading_astar(std, occ, fp, start, goal, start_heading=0)
    planner = GlobalPlanner(std, spec, footprints=fp, occupied=occ)
    with pytest.raises(BodyBlockedError, match="too narrow to pass or turn"):
        planner.plan(start, [goal], start_heading=0)
    # With a `narrowest` hook the answer says where: the disk's way, handed to it, passes
    # the corner, the place the body cannot turn in.
    seen = []

    def narrowest(cells):
        seen.append(cells)
        return "at the corner"

    planner = GlobalPlanner(std, spec, footprints=fp, occupied=occ, narrowest=narrowest)
    with pytest.raises(BodyBlockedError, match="narrowest place on the disk's way: at the corner"):
        planner.plan(start, [goal], start_heading=0)
    assert tuple(seen[0][0]) == start and tuple(seen[0][-1]) == goal
    assert np.any((seen[0][:, 0] >= 24) & (seen[0][:, 1] < 28))  # through the corner

    spec, occ, std, fp, start, goal = _l_bend(bay=True)
    path = heading_astar(std, occ, fp, start, goal, start_heading=0)
    assert tuple(path.cells[-1]) == goal and path.headings[0] == 0
    assert path.headings[-1] in (4, 12)  # along the north corridor at the end
    for c, h in zip(path.cells, path.headings, strict=True):
        assert _fits(occ, fp, tuple(c), int(h))
    changed = np.flatnonzero(path.headings[1:] != path.headings[:-1]) + 1
    assert np.all((path.cells[changed, 0] >= 18) & (path.cells[changed, 1] < 30))  # in the bay
    assert path.cost >= grid_astar(std, start, goal).cost
    # Through GlobalPlanner the turns fold into their cells: one entry per cell.
    planner_bay = GlobalPlanner(std, spec, footprints=fp, occupied=occ)
    plan = planner_bay.plan(start, [goal], start_heading=0)
    assert np.all(np.any(plan.cells[1:] != plan.cells[:-1], axis=1))
    assert len(plan.headings) == len(plan.cells) and plan.cost == pytest.approx(path.cost)
    assert set(plan.headings.tolist()) <= set(path.headings.tolist())
    assert plan.headings[0] == 0 and plan.headings[-1] in (4, 12)


def test_turns_on_the_spot_only_where_the_body_fits():
    """Start facing north in an open room, goal down a 0.3 m corridor running east: the plan
    turns on the spot in the room (where every heading fits), enters the corridor facing
    east or west, and never turns inside it."""
    spec, occ = _room()
    _wall(occ, 0, 60, 0, 60)
    occ[5:30, 10:50, 1:] = False  # room
    occ[30:58, 27:33, 1:] = False  # corridor east of it
    std, fp = _maps(spec, occ)
    path = heading_astar(std, occ, fp, (15, 30, K), (46, 30, K), start_heading=4)
    turned = np.flatnonzero(np.all(path.cells[1:] == path.cells[:-1], axis=1))
    assert len(turned) >= 2  # at least 45° on the spot
    for t in turned:
        c = tuple(path.cells[t])
        assert c[0] < 30 and _fits(occ, fp, c, int(path.headings[t + 1]))
    in_corridor = path.cells[:, 0] >= 32
    assert set(path.headings[in_corridor].tolist()) <= {0, 15, 1, 8, 7, 9}
    assert not np.any(in_corridor[1:][turned[turned + 1 < len(path.cells)]])


def test_turns_around_rather_than_walking_backwards():
    """Open room, the start heading pointing away from the goal (west, goal 2 m east): the
    plan turns on the spot and walks forwards; at least 90 % of its moves lie within 90° of
    the heading they are made at (without BACKWARD, every one of them is backwards)."""
    spec, occ = _room()
    std, fp = _maps(spec, occ)
    path = heading_astar(std, occ, fp, (10, 30, K), (50, 34, K), start_heading=8)
    d = np.diff(path.cells, axis=0)
    moved = np.any(d[:, :2] != 0, axis=1)
    assert np.count_nonzero(~moved) >= 6  # at least 135° on the spot
    yaw = 2 * np.pi * path.headings[:-1][moved] / fp.headings
    cos = (np.cos(yaw) * d[moved, 0] + np.sin(yaw) * d[moved, 1]) / np.hypot(*d[moved, :2].T)
    assert np.mean(cos >= -1e-9) >= 0.9


def test_backs_up_where_no_turn_fits():
    """A dead-end corridor the body fits only lengthwise, facing its closed end with the goal
    behind: turning is impossible, so the plan backs out (a finite, dearer move)."""
    spec, occ = _room()
    _wall(occ, 0, 60, 0, 60)
    occ[5:30, 10:50, 1:] = False  # room
    occ[30:58, 27:33, 1:] = False  # corridor east of it
    std, fp = _maps(spec, occ)
    path = heading_astar(std, occ, fp, (46, 30, K), (15, 30, K), start_heading=0)
    in_corridor = path.cells[:, 0] >= 32
    assert set(path.headings[in_corridor].tolist()) == {0}  # backed out facing east


def test_heuristic_is_admissible_on_random_grids():
    """Seeded random pillar fields: the heading search costs at least the position-only
    search, and the position-only distance heuristic finds the same optimum as the octile
    one (an inadmissible heuristic would find a dearer path on some of them); weighted, it
    stays within its factor of the optimum."""
    rng = np.random.default_rng(21)
    solved = 0
    for _ in range(25):
        spec, occ = _room(24, 24, 8)
        for _ in range(rng.integers(3, 9)):
            i, j = rng.integers(0, 22, size=2)
            a, b = rng.integers(1, 5, size=2)
            _wall(occ, i, i + a, j, j + b)
        std, fp = _maps(spec, occ)
        cells = np.argwhere(std)
        if len(cells) < 2:
            continue
        s, t = (tuple(int(v) for v in cells[n]) for n in rng.choice(len(cells), 2, replace=False))
        try:
            pos = grid_astar(std, s, t)
        except NoPathError:
            continue
        try:
            exact = heading_astar(std, occ, fp, s, t)
        except BodyBlockedError:
            continue
        octile = heading_astar(std, occ, fp, s, t, exact_heuristic=False)
        assert exact.cost >= pos.cost - 1e-9
        assert exact.cost == pytest.approx(octile.cost, abs=1e-9)
        heavy = heading_astar(std, occ, fp, s, t, weight=1.5)  # weighted A*: bounded
        assert exact.cost - 1e-9 <= heavy.cost <= 1.5 * exact.cost + 1e-9
        fit = [h for h in range(fp.headings) if _fits(occ, fp, s, h)]
        h0 = int(rng.choice(fit))  # backward moves cost more only from a known heading
        facing = heading_astar(std, occ, fp, s, t, start_heading=h0)
        blind = heading_astar(std, occ, fp, s, t, start_heading=h0, exact_heuristic=False)
        assert facing.cost == pytest.approx(blind.cost, abs=1e-9)
        assert facing.cost >= exact.cost - 1e-9
        solved += 1
    assert solved >= 10


def test_stairs10_heading_aware_plan():
    from hyperguider import load_robot
    from hyperguider.planning import world as world_module
    from hyperguider.planning.world import PlanningWorld
    from hyperguider.scene import load_scene

    scene = load_scene("stairs10")
    world = PlanningWorld(scene, load_robot("go1"), heading_aware=True)
    # The world loaded the heading kernels on a background thread, for the arrays it hands
    # them: the first plan compiles and loads nothing (run alone, this fails without it).
    world_module._HEADING_WARM.join()
    loaded = list(hk.search.signatures)
    plan = world.plan_global(world.seat(scene.start), world.seat(scene.goal))
    assert list(hk.search.signatures) == loaded
    assert not plan.partial and plan.headings is not None
    assert len(plan.headings) == len(plan.cells) and plan.heading_bins == 16
    assert tuple(plan.cells[-1]) == world.snap(world.seat(scene.goal), "goal")
    assert plan.cells[-1][2] - plan.cells[0][2] >= 18  # up the 1 m of stairs
    assert np.all(np.abs(plan.yaws()) < 0.5)  # it faces up the stairs, as it starts
    world.heading_aware = False
    disk = world.plan_global(world.seat(scene.start), world.seat(scene.goal))
    assert disk.headings is None and plan.cost >= disk.cost - 1e-9


def test_relaxed_heuristic_knows_a_corner_the_body_cannot_turn():
    """The body-aware cost-to-go (moves only between cells sharing a run of fitting headings
    the body can turn within): without the bay, the backward search alone proves the corner
    impassable, so the forward search expands the start node and nothing else (the plain
    position-only distance, the heuristic before, let it flood every heading of the west arm);
    with the bay, it finds the octile search's optimum with fewer node expansions."""
    spec, occ, std, fp, start, goal = _l_bend(bay=False)
    with pytest.raises(BodyBlockedError, match=r"\(1 cell-heading states reachable\)"):
        heading_astar(std, occ, fp, start, goal, start_heading=0)
    spec, occ, std, fp, start, goal = _l_bend(bay=True)
    exact = heading_astar(std, occ, fp, start, goal, start_heading=0)
    octile = heading_astar(std, occ, fp, start, goal, start_heading=0, exact_heuristic=False)
    assert exact.cost == pytest.approx(octile.cost, abs=1e-9)
    assert exact.expansions < octile.expansions


def test_local_planner_takes_the_plans_headings(monkeypatch):
    """The local planner aims the trunk at the heading-aware plan's yaw at each cell (not at
    the look-ahead direction) and asks for every plan with the body's heading: with the
    plan's headings turned to 45° on stairs10's straight climb, the yaw targets are 45°
    (the look-ahead direction is ~0°), and the first plan starts at the start's heading bin."""
    import math
    from dataclasses import replace

    import hyperguider.planning.world as world_mod
    from hyperguider.planning.global_planner import GlobalPlanner
    from hyperguider.planning.local_planner import LocalPlanner
    from hyperguider.planning.local_types import LocalPlannerParams
    from hyperguider.session import Session

    monkeypatch.setattr(world_mod, "HEADING_AWARE", True)
    asked, yaws = [], []
    plan = GlobalPlanner.plan

    def turned(self, *args, **kw):
        asked.append(kw.get("start_heading"))
        out = plan(self, *args, **kw)
        return replace(out, headings=np.full_like(out.headings, 2))

    pose = LocalPlanner._pose_over_ground

    def spy(self, xy, z, yaw):
        yaws.append(yaw)
        return pose(self, xy, z, yaw)

    monkeypatch.setattr(GlobalPlanner, "plan", turned)
    monkeypatch.setattr(LocalPlanner, "_pose_over_ground", spy)
    with Session("stairs10", "go1", autoplan=False, params=LocalPlannerParams(max_states=40)) as s:
        s.iterate()
        start_bin = round(s.world.seat(s.scene.start).yaw / (2 * math.pi) * 16) % 16
    assert asked and asked[0] == start_bin
    assert len(yaws) >= 11  # the first places the start state, at the start pose's yaw
    assert np.allclose(yaws[1:11], math.pi / 4)


def test_one_pass_masks_match_each_headings_footprint_check():
    """The mask a search computes (one pass over the union of the headings' columns, bit
    words per band) is, bit for bit, the per-heading footprint check, on seeded fields of
    pillars, low steps and overhangs, with a trunk longer than the stance so that both bands
    are asked for."""
    from hyperguider.planning import _mask_kernel as mk
    from hyperguider.planning.heading_astar import _columns

    body = BodyShape((-0.2, 0.2, -0.1, 0.1), (-0.35, 0.35, -0.06, 0.06), -0.05)
    rng = np.random.default_rng(7)
    partial = 0
    for _ in range(6):
        spec, occ = _room(30, 30, 10)
        for _ in range(12):
            i, j = rng.integers(0, 28, size=2)
            a, b = rng.integers(1, 4, size=2)
            z0 = int(rng.integers(1, 8))
            occ[i : i + a, j : j + b, z0 : z0 + int(rng.integers(1, 4))] = True
        occ.setflags(write=False)  # as in _maps
        std = standable_cells(occ, spec, PARAMS)
        fp = heading_footprints(body, spec, PARAMS)
        assert set(np.unique(fp.offsets[:, 2])) == {0, 1}
        union, need = _columns(fp)
        blocked = np.zeros((2, need.shape[2]), np.uint64)
        full = (1 << fp.headings) - 1
        for i, j, k in np.argwhere(std):
            m = mk._mask(occ, i, j, k, need, union, blocked, fp.rise_n, fp.above_n, fp.trunk_lo)
            ref = sum(1 << h for h in range(fp.headings) if _fits(occ, fp, (i, j, k), h))
            assert m == ref, (i, j, k)
            partial += 0 < ref < full
    assert partial > 50  # the fields do block some headings but not all


def test_backward_rows_follow_each_cells_runs():
    """A cell's runs get consecutive backward rows in bin order, a run wrapping past bin 0
    included; a full mask is one run (one row); a cell without rows answers -1."""
    from hyperguider.planning._mask_kernel import UNQUEUED, add_runs, run_row

    nh, base = 16, 7 << 32
    state = np.full(3, base + UNQUEUED, np.int64)
    wrap = (1 << 14) | (1 << 15) | 1 | 2 | (1 << 5) | (1 << 6)  # runs {5, 6} and {14..1}
    assert run_row(0, 5, wrap, nh, state) == -1
    assert add_runs(0, wrap, nh, state, base, 10) == 12
    assert run_row(0, 5, wrap, nh, state) == 10
    assert run_row(0, 14, wrap, nh, state) == 11
    assert add_runs(1, (1 << nh) - 1, nh, state, base, 12) == 13
    assert run_row(1, 0, (1 << nh) - 1, nh, state) == 12
    assert (state[:2] >> 32 == 7).all()  # the generation stamp (the mask's "known") stays


def test_guided_backward_search_is_heavier_than_the_guide(monkeypatch):
    """On a guided grid the backward heuristic search is weighted by `BACK_WEIGHT` (1.25), not
    the guide's 1.05: through a room of staggered walls it expands fewer (cell, run) nodes,
    and the way stays within that weight of the unguided heading search's optimum."""
    import hyperguider.planning.heading_astar as ha
    from hyperguider.planning.guide import CoarseGuide

    spec, occ = _room(nx=160, ny=60)
    for n, i in enumerate(range(20, 150, 20)):  # walls from alternate sides, gaps of 0.8 m
        _wall(occ, i, i + 2, 0, 44) if n % 2 == 0 else _wall(occ, i, i + 2, 16, 60)
    std, fp = _maps(spec, occ)
    start, goal = (5, 30, K), (155, 30, K)
    guide = CoarseGuide(std).for_goal(start)
    exact = heading_astar(std, occ, fp, start, goal, start_heading=0)
    heavy = heading_astar(std, occ, fp, start, goal, start_heading=0, guide=guide, weight=1.05)
    monkeypatch.setattr(ha, "BACK_WEIGHT", 1.05)
    light = heading_astar(std, occ, fp, start, goal, start_heading=0, guide=guide, weight=1.05)
    assert heavy.heuristic_expansions < light.heuristic_expansions
    assert exact.cost - 1e-9 <= heavy.cost <= 1.25 * 1.05 * exact.cost


def test_weights_in_the_move_costs_reach_the_heuristic():
    """With `position_in_cost` (the local planner's requests) the backward heuristic search
    pays each cell's positional weight as the forward moves do: across a costly strip the
    search stays optimal (the octile search's cost) and expands few nodes. Before, the
    heuristic knew the lengths only, and every heading of every cell before the strip was
    expanded (stairs10's terrain prior: 41.5k nodes instead of 174)."""
    spec, occ = _room()
    std, fp = _maps(spec, occ)
    strip = {(i, j, k): 8.0 for i in range(28, 32) for j in range(60) for k in range(10)}
    start, goal = (10, 30, K), (50, 30, K)
    kw = dict(start_heading=0, position_weights=strip, position_in_cost=True)
    exact = heading_astar(std, occ, fp, start, goal, **kw)
    octile = heading_astar(std, occ, fp, start, goal, exact_heuristic=False, **kw)
    assert exact.cost == pytest.approx(octile.cost, abs=1e-9)
    assert exact.cost >= 40 + 4 * 8.0 - 1e-9  # across the strip: it pays for it
    assert exact.expansions <= 2 * len(exact.cells)
