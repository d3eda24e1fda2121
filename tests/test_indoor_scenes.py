"""The indoor built-ins modelled after real floor plans (apartment, office) and their noisy
point clouds (apartment-scan, office-scan): they load, hold doors wide open, half open and ajar
in real frame widths, build maps, and give a global path room to room through the open doors;
the ajar door keeps go1 out."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from hyperguider.errors import NoPathError
from hyperguider.scene import load_scene
from hyperguider.scene._load import builtin_dir
from hyperguider.session import Session

# The default route of each scene and the wide-open frames it must pass: (wall axis, wall
# position, opening from, to), all in metres (scenes/tools/indoor_plans.py).
ROUTE_DOORS = {
    "apartment": [("y", 3.0, 2.0, 2.9), ("y", 4.3, 7.2, 8.1)],
    "office": [("y", 3.85, 2.0, 2.9), ("y", 5.55, 5.0, 5.9)],
}
SESSIONS: dict[str, Session] = {}


@pytest.fixture(scope="module")
def session():
    """One session per scene, built on first use and shared by this module's tests."""

    def get(name: str) -> Session:
        if name not in SESSIONS:
            SESSIONS[name] = Session(name, "go1", autoplan=False)
        return SESSIONS[name]

    yield get
    for s in SESSIONS.values():
        s.close()
    SESSIONS.clear()


def _boxes(name: str) -> list[dict]:
    return tomllib.loads((builtin_dir() / f"{name}.toml").read_text())["box"]


@pytest.mark.parametrize("name", ["apartment", "office"])
def test_doors_open_half_open_and_ajar_in_real_frames(name):
    boxes = _boxes(name)
    # A wall head spans its frame: its length along the wall is the frame's clear width.
    widths = [max(b["size"][:2]) for b in boxes if "-head-" in b["name"]]
    assert len(widths) >= 5 and all(0.8 - 1e-9 <= w <= 0.9 + 1e-9 for w in widths), widths
    # A leaf's angle to the nearest axis: 0 wide open (square to its wall), 45 half open, 15
    # ajar (walls run along x or y).
    angles = []
    for b in boxes:
        if b["name"].startswith("door-"):
            a = abs(b.get("yaw_deg", 0.0)) % 90.0
            angles.append(round(min(a, 90.0 - a)))
    assert {0, 15, 45} <= set(angles), angles
    scene = load_scene(name)
    b = scene.bounds()
    assert np.all(b[1, :2] - b[0, :2] <= [12.0, 10.0])


def _crosses(xy: np.ndarray, axis: str, at: float, lo: float, hi: float) -> bool:
    """The path crosses the wall line `axis` = at within [lo, hi] of the other coordinate."""
    k, j = (1, 0) if axis == "y" else (0, 1)
    side = np.sign(xy[:, k] - at)
    idx = np.nonzero(side[:-1] * side[1:] <= 0)[0]
    return bool(len(idx)) and all(lo <= xy[i, j] <= hi for i in idx)


@pytest.mark.parametrize("name", ["apartment", "office", "apartment-scan", "office-scan"])
def test_default_route_has_a_global_path_through_the_open_doors(session, name):
    s = session(name)
    world = s.world
    area = float(s.snapshot().standable.cells.sum()) * world.spec.voxel_size**2
    assert area > 20.0, area  # the rooms' floors, not a few scraps
    # Standable floor where the points (or the slab) say: at 0 within the scan's noise.
    floor = world.surface.height_below(np.array([[*s.scene.start.xyz[:2], 0.5]]), 1.0)
    np.testing.assert_allclose(floor, 0.0, atol=0.015)
    plan = s.plan_global()
    assert not plan.partial
    xy = world.spec.index_to_world(plan.cells)[:, :2]
    np.testing.assert_allclose(xy[-1], s.scene.goal.xyz[:2], atol=0.08)
    for door in ROUTE_DOORS[name.removesuffix("-scan")]:
        assert _crosses(xy, *door), door


def test_the_ajar_bathroom_door_keeps_go1_out(session):
    """0.165 m between the ajar leaf and its jamb: go1's body does not fit, so the bathroom
    floor is a region of its own and the global search says so."""
    s = session("apartment")
    start, goal = s.state.start, s.state.goal
    try:
        s.set_start((6.5, 3.65, start.xyz[2]))
        s.set_goal((4.9, 5.5, goal.xyz[2]))
        with pytest.raises(NoPathError, match="separate regions|cannot be reached"):
            s.plan_global()
    finally:
        s.set_start(start.xyz)
        s.set_goal(goal.xyz)
    assert math.isfinite(s.plan_global().cost)


def test_the_kitchenette_start_stands_on_the_scan_and_a_floor_bump_says_what_it_touches(
    session, tmp_path
):
    # office-scan's kitchenette start: the 1 cm noise spreads the floor across the voxel
    # boundary at 2.5 cm; without snapping each noisy surface into one voxel a column that
    # leaves one-voxel bumps (tops ~3 cm up), and the right rear shank touches one there.
    from hyperguider.errors import InvalidPoseError
    from hyperguider.pose import Pose

    here = Pose((10.4, 2.6, 0.28), 0.0)
    s = session("office-scan")
    s.world.local_planner(s.params).initial_state(s.world.seat(here))  # stands: no bumps
    text = (builtin_dir() / "office-scan.toml").read_text()
    mesh = (builtin_dir() / "meshes" / "office-scan.ply").as_posix()
    text = text.replace(
        'file = "meshes/office-scan.ply"', f'file = "{mesh}"\nsnap_surfaces = false'
    )
    (tmp_path / "bumpy.toml").write_text(text)
    with Session(load_scene(tmp_path / "bumpy.toml"), "go1", autoplan=False) as b:
        lp = b.world.local_planner(b.params)
        with pytest.raises(InvalidPoseError, match=r"collides there \(RR_calf touches the "
                           r"scene at z = 0\.0[0-9]+ m, [0-9]+ mm deep\)"):  # fmt: skip
            lp.initial_state(b.world.seat(here))
