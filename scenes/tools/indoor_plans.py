"""Floor plans of the built-in indoor scenes `apartment` and `office`, as data.

Both are modelled after typical real plans (no building mesh with a permissive licence ships in
a package this project may install): `apartment` after a two-bedroom European flat of about
75 m² (living room and kitchen on the south side, two bedrooms and a bathroom on the north,
a 1.2 m hall between them), `office` after a small speculative office floor (a 1.6 m central
corridor, an open-plan office, a meeting room and a kitchenette on one side, two cellular
offices and a store on the other). Interior walls are 0.10 m, outer walls 0.20 m, 2.4 m high;
door frames are 0.80-0.90 m clear and 2.05 m high, with a wall head above.

A door leaf (0.04 m thick) hangs from one jamb and turns by `open_deg` from closed: 90 is wide
open, 45 half open, 15 ajar. `make_indoor.py` writes the scene files from these plans,
`make_scans.py` samples them into point clouds and `measure_routes.py` measures the doors and
plans the routes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WALL_H = 2.4
DOOR_H = 2.05
LEAF_T = 0.04
LEAF_GAP = 0.01
"""Clearance between the leaf and the floor, and between the leaf and each jamb (m)."""
INNER, OUTER = 0.10, 0.20


@dataclass(frozen=True)
class Door:
    """An opening in a wall: `lo`..`hi` along the wall's axis, clear width hi - lo."""

    name: str
    lo: float
    hi: float
    open_deg: float | None
    """None: an open doorway without a leaf."""
    hinge_at_lo: bool = True
    swing: int = 1
    """+1: the leaf turns towards +y (an x wall) or +x (a y wall); -1 the other way."""


@dataclass(frozen=True)
class Wall:
    """A straight wall along x (`axis` 'x', at y = `at`) or along y (at x = `at`)."""

    name: str
    axis: str
    at: float
    lo: float
    hi: float
    thickness: float = INNER
    doors: tuple[Door, ...] = ()


@dataclass(frozen=True)
class Route:
    name: str
    start: tuple[float, float]
    goal: tuple[float, float]
    doors: tuple[str, ...]
    """The doors the route passes, in order."""


@dataclass(frozen=True)
class Plan:
    name: str
    description: str
    kind: str
    size: tuple[float, float]
    walls: tuple[Wall, ...]
    furniture: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float], str], ...]
    """(name, centre, size, terrain) boxes; a table is its top and four legs."""
    routes: tuple[Route, ...]


def wall_boxes(w: Wall) -> list[tuple[str, tuple[float, float, float], tuple[float, float, float]]]:
    """(name, centre, size) boxes of a wall: its segments between openings and a head over
    each opening."""
    cuts = sorted(w.doors, key=lambda d: d.lo)
    spans, at = [], w.lo
    for d in cuts:
        spans.append((f"{w.name}-{len(spans)}", at, d.lo, 0.0, WALL_H))
        spans.append((f"{w.name}-head-{d.name}", d.lo, d.hi, DOOR_H, WALL_H))
        at = d.hi
    spans.append((f"{w.name}-{len(spans)}", at, w.hi, 0.0, WALL_H))
    out = []
    for name, a, b, z0, z1 in spans:
        if b - a < 1e-6:
            continue
        mid, length = (a + b) / 2, b - a
        zc, h = (z0 + z1) / 2, z1 - z0
        if w.axis == "x":
            out.append((name, (mid, w.at, zc), (length, w.thickness, h)))
        else:
            out.append((name, (w.at, mid, zc), (w.thickness, length, h)))
    return out


Vec3 = tuple[float, float, float]


def leaf_box(w: Wall, d: Door) -> tuple[Vec3, Vec3, float]:
    """(centre, size, yaw_deg) of a door's leaf, hinged at the jamb, turned by open_deg."""
    length = d.hi - d.lo - 2 * LEAF_GAP
    theta = math.radians(d.open_deg or 0.0)
    along = 1.0 if d.hinge_at_lo else -1.0
    hinge = (d.lo + LEAF_GAP) if d.hinge_at_lo else (d.hi - LEAF_GAP)
    # In the wall's own frame (u along the wall, v across it) the leaf turns about a pivot
    # flush with the face it swings towards, so that closed it fills the frame.
    du, dv = along * math.cos(theta), d.swing * math.sin(theta)
    pu = hinge + du * length / 2
    pv = d.swing * (w.thickness - LEAF_T) / 2 + dv * length / 2
    zc, h = LEAF_GAP + (DOOR_H - 2 * LEAF_GAP) / 2, DOOR_H - 2 * LEAF_GAP
    if w.axis == "x":
        return (pu, w.at + pv, zc), (length, LEAF_T, h), math.degrees(math.atan2(dv, du))
    # A y wall: u is world y, v is world x.
    return (w.at + pv, pu, zc), (length, LEAF_T, h), math.degrees(math.atan2(du, dv))


def _table(name: str, x: float, y: float, sx: float, sy: float, h: float = 0.74) -> list:
    """A table as its 4 cm top and four 5 cm legs (a robot may walk under it)."""
    top = (f"{name}-top", (x, y, h - 0.02), (sx, sy, 0.04), "wood")
    legs = [
        (
            f"{name}-leg{i}",
            (x + ex * (sx / 2 - 0.05), y + ey * (sy / 2 - 0.05), (h - 0.04) / 2),
            (0.05, 0.05, h - 0.04),
            "wood",
        )
        for i, (ex, ey) in enumerate(((-1, -1), (1, -1), (1, 1), (-1, 1)))
    ]
    return [top, *legs]


def _box(name: str, x: float, y: float, sx: float, sy: float, h: float, terrain="wood") -> tuple:
    """A piece of furniture standing on the floor."""
    return (name, (x, y, h / 2), (sx, sy, h), terrain)


def _outer(sx: float, sy: float) -> tuple[Wall, ...]:
    t = OUTER
    return (
        Wall("outer-s", "x", t / 2, 0.0, sx, t),
        Wall("outer-n", "x", sy - t / 2, 0.0, sx, t),
        Wall("outer-w", "y", t / 2, t, sy - t, t),
        Wall("outer-e", "y", sx - t / 2, t, sy - t, t),
    )


APARTMENT = Plan(
    name="apartment",
    description="A two-bedroom flat (10 x 7.5 m): hall, living room, kitchen, bath; "
    "doors open, half open, ajar",
    kind="a typical two-bedroom European flat of about 75 m²",
    size=(10.0, 7.5),
    walls=(
        *_outer(10.0, 7.5),
        Wall(
            "hall-s",
            "x",
            3.0,
            0.2,
            9.8,
            doors=(
                Door("living", 2.0, 2.9, 90.0, hinge_at_lo=True, swing=-1),
                Door("kitchen", 7.4, 8.3, None),
            ),
        ),
        Wall(
            "hall-n",
            "x",
            4.3,
            0.2,
            9.8,
            doors=(
                Door("bedroom1", 2.6, 3.45, 45.0, hinge_at_lo=True, swing=1),
                Door("bath", 4.7, 5.5, 15.0, hinge_at_lo=True, swing=1),
                Door("bedroom2", 7.2, 8.1, 90.0, hinge_at_lo=False, swing=1),
            ),
        ),
        Wall("living-kitchen", "y", 5.5, 0.2, 2.95),
        Wall("bedroom1-bath", "y", 4.2, 4.35, 7.3),
        Wall("bath-bedroom2", "y", 6.3, 4.35, 7.3),
    ),
    furniture=(
        _box("sofa-seat", 1.4, 0.65, 2.0, 0.9, 0.42),
        _box("sofa-back", 1.4, 0.32, 2.0, 0.24, 0.85),
        _box("coffee-table", 1.4, 1.6, 1.0, 0.55, 0.40),
        _box("bookcase", 0.38, 2.1, 0.35, 1.2, 1.8),
        _box("sideboard", 5.2, 1.5, 0.45, 1.6, 0.5),
        _box("counter", 7.7, 0.5, 3.6, 0.6, 0.9, "concrete"),
        *_table("dining", 7.6, 1.9, 1.4, 0.8),
        _box("chair-w", 6.65, 1.9, 0.45, 0.45, 0.9),
        _box("chair-e", 8.55, 1.9, 0.45, 0.45, 0.9),
        _box("double-bed", 1.2, 6.3, 2.0, 1.6, 0.5),
        _box("nightstand", 0.45, 5.25, 0.45, 0.4, 0.55),
        _box("wardrobe", 3.85, 6.6, 0.6, 1.2, 2.0),
        _box("bathtub", 5.25, 6.9, 1.7, 0.75, 0.55, "concrete"),
        _box("washbasin", 6.0, 5.5, 0.45, 0.6, 0.85, "concrete"),
        _box("single-bed", 9.3, 6.2, 0.9, 2.0, 0.5),
        *_table("desk", 6.7, 6.6, 0.6, 1.2),
        _box("shelf", 7.6, 7.12, 1.0, 0.35, 1.8),
    ),
    routes=(
        Route("living-bedroom2", (3.6, 1.5), (7.8, 6.0), ("living", "bedroom2")),
        Route("living-bedroom1", (3.6, 1.5), (3.1, 6.0), ("living", "bedroom1")),
        Route("hall-bath", (6.5, 3.65), (4.9, 5.5), ("bath",)),
    ),
)

OFFICE = Plan(
    name="office",
    description="An office floor (12 x 9 m): corridor, open office, meeting room, offices; "
    "doors open, half open, ajar",
    kind="a small speculative office floor with a central corridor",
    size=(12.0, 9.0),
    walls=(
        *_outer(12.0, 9.0),
        Wall(
            "corridor-s",
            "x",
            3.85,
            0.2,
            11.8,
            doors=(
                Door("open-office", 2.0, 2.9, 90.0, hinge_at_lo=True, swing=-1),
                Door("meeting", 7.0, 7.9, 45.0, hinge_at_lo=False, swing=-1),
                Door("kitchenette", 10.0, 10.9, None),
            ),
        ),
        Wall(
            "corridor-n",
            "x",
            5.55,
            0.2,
            11.8,
            doors=(
                Door("office1", 2.5, 3.35, 15.0, hinge_at_lo=True, swing=1),
                Door("office2", 5.0, 5.9, 90.0, hinge_at_lo=True, swing=1),
                Door("store", 9.5, 10.3, 45.0, hinge_at_lo=True, swing=1),
            ),
        ),
        Wall("open-meeting", "y", 6.0, 0.2, 3.8),
        Wall("meeting-kitchenette", "y", 9.0, 0.2, 3.8),
        Wall("office1-office2", "y", 4.0, 5.6, 8.8),
        Wall("office2-store", "y", 8.0, 5.6, 8.8),
    ),
    furniture=(
        *_table("desk-a", 1.5, 1.0, 1.6, 0.8),
        *_table("desk-b", 4.0, 1.0, 1.6, 0.8),
        *_table("desk-c", 1.5, 2.4, 1.6, 0.8),
        *_table("desk-d", 4.0, 2.4, 1.6, 0.8),
        _box("open-shelf", 0.38, 3.0, 0.35, 1.2, 1.8),
        *_table("meeting-table", 7.5, 1.7, 1.0, 1.6),
        _box("chair-1", 6.75, 1.3, 0.45, 0.45, 0.9),
        _box("chair-2", 6.75, 2.1, 0.45, 0.45, 0.9),
        _box("chair-3", 8.25, 1.3, 0.45, 0.45, 0.9),
        _box("chair-4", 8.25, 2.1, 0.45, 0.45, 0.9),
        _box("counter", 11.5, 1.65, 0.6, 2.5, 0.9, "concrete"),
        _box("fridge", 11.45, 3.4, 0.7, 0.7, 1.8, "concrete"),
        *_table("kitchen-table", 10.0, 1.5, 0.8, 0.8),
        *_table("desk-1", 1.2, 8.2, 1.6, 0.8),
        _box("shelf-1", 0.38, 6.8, 0.35, 1.2, 1.8),
        *_table("desk-2", 6.0, 8.2, 1.6, 0.8),
        _box("cabinet-2", 7.6, 6.3, 0.5, 0.8, 1.0),
        _box("store-shelf-w", 8.5, 7.5, 0.4, 2.0, 2.0),
        _box("store-shelf-m", 10.2, 7.6, 0.4, 2.0, 2.0),
        _box("store-shelf-e", 11.55, 7.2, 0.4, 3.0, 2.0),
    ),
    routes=(
        Route("open-office-office2", (5.4, 1.8), (6.0, 6.8), ("open-office", "office2")),
        Route("open-office-meeting", (5.4, 1.8), (6.6, 3.0), ("open-office", "meeting")),
        Route("corridor-office1", (5.0, 4.7), (2.5, 6.8), ("office1",)),
        Route("kitchenette-store", (10.4, 2.6), (9.2, 6.3), ("kitchenette", "store")),
    ),
)

PLANS = {p.name: p for p in (APARTMENT, OFFICE)}
