"""The broad phase for virtual boxes (issue 21): the same contacts as pairing every robot
shape with every box, and edits (add, move, remove) reach it."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from hyperguider.robot import CollisionWorld, RobotWorkspace, load_robot


@pytest.fixture(scope="module")
def go1():
    return load_robot("go1")


def _key(contacts) -> list[tuple]:
    """Contacts as sortable tuples: link, leg, sole, box, depth, point, normal (rounded to
    well below any tolerance, so that equal contacts are equal tuples)."""
    return sorted(
        (
            c.link,
            c.leg,
            c.foot,
            c.obstacle or "",
            round(c.depth, 12),
            *np.round(c.point, 12),
            *np.round(c.normal, 12),
        )
        for c in contacts
    )


def _random_q(go1, rng) -> np.ndarray:
    """A pose near standing, trunk shifted, tilted and turned, legs bent at random."""
    q = np.array(go1.nominal_q)
    q[:3] += rng.uniform([-0.3, -0.3, -0.12], [0.3, 0.3, 0.05])
    ax = rng.normal(size=3)
    ax /= np.linalg.norm(ax)
    angle = rng.uniform(0, 0.4)
    yaw = rng.uniform(-np.pi, np.pi)
    import pinocchio as pin

    R = pin.rpy.rpyToMatrix(0.0, 0.0, yaw) @ pin.exp3(ax * angle)
    q[3:7] = pin.Quaternion(R).coeffs()
    q[7:] += rng.uniform(-0.4, 0.4, len(q) - 7)
    return q


def _random_boxes(world: CollisionWorld, rng, n: int, spread: float) -> None:
    for i in range(n):
        c = rng.uniform([-spread, -spread, 0.0], [spread, spread, 0.5])
        s = rng.uniform(0.02, 0.25, 3)
        if i % 3 == 0:
            world.add_box(f"b{i}", c, s, rotation=_random_rotation(rng))
        else:
            world.add_box(f"b{i}", c, s, yaw=float(rng.uniform(-3, 3)))


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def test_same_contacts_as_all_pairs(go1):
    """Random poses against random box sets (and a floor): every check reports exactly the
    contacts of the all-pairs check, links, boxes, depths, points and normals."""
    rng = np.random.default_rng(21)
    floor = trimesh.creation.box(extents=(4, 4, 0.2))
    floor.apply_translation((0, 0, -0.1))
    broad, pairs = RobotWorkspace(go1), RobotWorkspace(go1, broadphase=False)
    assert broad._box_phase is not None and pairs._box_phase is None
    touching = 0
    for trial in range(4):
        world = CollisionWorld(floor if trial % 2 else None)
        _random_boxes(world, rng, 40, spread=0.6)
        for _ in range(15):
            q = _random_q(go1, rng)
            standing = rng.random(4) < 0.7
            for feet in (True, False):
                a = broad.collide(world, q, ignore_feet=feet, standing=standing)
                b = pairs.collide(world, q, ignore_feet=feet, standing=standing)
                assert _key(a) == _key(b)
                touching += any(c.obstacle is not None for c in a)
            assert broad.collides(world, q, ignore_feet=False) == pairs.collides(
                world, q, ignore_feet=False
            )
            for leg in range(4):
                a = broad.collide_leg(world, q, leg, standing=bool(standing[leg]))
                b = pairs.collide_leg(world, q, leg, standing=bool(standing[leg]))
                assert _key(a) == _key(b)
    assert touching > 20  # the poses do hit boxes: the comparison is not over empty lists


def test_boxes_far_away_never_reach_the_narrow_phase(go1):
    """2,000 boxes away from the robot: no (shape, box) pair survives the broad phase, and
    the contacts with the one box under the trunk are found."""
    rng = np.random.default_rng(5)
    world = CollisionWorld()
    for i in range(2000):
        xy = rng.uniform(2.0, 6.0, 2) * rng.choice([-1, 1], 2)
        world.add_box(f"far{i}", [xy[0], xy[1], 0.1], [0.05, 0.05, 0.05])
    ws = RobotWorkspace(go1)
    q = np.array(go1.nominal_q)
    assert ws.collide(world, q) == []
    assert ws._box_phase.pairs(ws.data, ws._all_shapes, ws._boxes) == []
    world.add_box("near", [0.0, 0.0, go1.standing_height], [0.1, 0.1, 0.1])
    contacts = ws.collide(world, q)
    assert contacts and {c.obstacle for c in contacts} == {"near"}
    pairs = ws._box_phase.pairs(ws.data, ws._all_shapes, ws._boxes)
    assert pairs and {ws._boxes.ids[b] for _, b in pairs} == {"near"}


def test_moving_and_removing_a_box_updates_the_broad_phase(go1):
    """A box moved onto the robot is found, moved away is gone, removed stays gone; the other
    boxes' contacts are untouched, and each edit is one snapshot shared by workspaces."""
    world = CollisionWorld()
    h = go1.standing_height
    world.add_box("keep", [0.0, 0.0, h + 0.08], [0.3, 0.3, 0.1])
    world.add_box("mover", [3.0, 0.0, h], [0.2, 0.2, 0.2])
    a, b = RobotWorkspace(go1), RobotWorkspace(go1)
    q = np.array(go1.nominal_q)
    assert {c.obstacle for c in a.collide(world, q)} == {"keep"}
    world.update_box("mover", [0.0, 0.0, h], [0.2, 0.2, 0.2], yaw=0.4)
    assert {c.obstacle for c in a.collide(world, q)} == {"keep", "mover"}
    assert {c.obstacle for c in b.collide(world, q)} == {"keep", "mover"}
    assert a._boxes is b._boxes  # one snapshot per version, shared
    world.update_box("mover", [0.0, 2.0, h], [0.2, 0.2, 0.2])
    assert {c.obstacle for c in a.collide(world, q)} == {"keep"}
    world.update_box("mover", [0.0, 0.0, h], [0.2, 0.2, 0.2])
    world.remove_box("keep")
    assert {c.obstacle for c in a.collide(world, q)} == {"mover"}
    world.remove_box("mover")
    assert a.collide(world, q) == [] and not a.collides(world, q, ignore_feet=False)
    assert a._boxes.ids == ()


def test_grid_finds_exactly_the_overlapping_boxes():
    """The box grid's answer is the brute-force AABB overlap, for small boxes, boxes across
    cell borders and negative coordinates, and wide boxes kept out of the grid."""
    from hyperguider.robot import _box_phase

    rng = np.random.default_rng(8)
    lo = rng.uniform(-6, 6, (600, 3))
    size = rng.uniform(0.01, 0.8, (600, 3))
    size[:5, :2] = rng.uniform(5, 20, (5, 2))  # wide: more than WIDE cells
    hi = lo + size
    cells, wide = _box_phase._grid(lo, hi)
    assert set(wide) == set(range(5))
    boxes = _box_phase.BoxSet((), (), (), lo, hi, cells, wide, np.hstack([lo, hi]).tolist())
    for _ in range(300):
        a = rng.uniform(-7, 7, 3)
        b = a + rng.uniform(0, 2, 3)
        want = np.flatnonzero(np.all(lo <= b, axis=1) & np.all(hi >= a, axis=1))
        assert boxes.near(a, b) == want.tolist()
        assert boxes.any_near(a, b) or not len(want)
