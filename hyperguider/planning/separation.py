"""What separates two cells no standable path joins, and where: a gap narrower than the body,
too little headroom, or a step higher than the feet may climb.

Found by relaxing one criterion of the standable rule at a time (the body disk removed; the
trunk allowed down to the floor with no clearance; any step, and the legs stretched), in
that order: the first relaxed map that joins the two cells gives a path, the cells of it the
real rule closes are the place, and the measurement there (`planning.passability`) names
the cause in metres.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from ..errors import NoPathError
from ..mapping.grid import GridSpec
from ..mapping.standable import Standability, standable_cells
from .grid_astar import grid_astar
from .passability import BodyNeeds, profile

STRETCH = 1.0
"""Metres the step relaxation adds to the trunk's highest standing height (so a step of up to
that much more can be climbed in the relaxed map)."""


@dataclass(frozen=True)
class Separation:
    """Why no path joins two cells."""

    cause: str
    """'width', 'headroom', 'step' or 'closed' (no single relaxation joins them)."""
    position: np.ndarray | None
    """(3,) world position of the closing place (m); None when 'closed'."""
    measured: float
    """The measured width, headroom or step there (m); nan when 'closed'."""
    needed: float
    """What the robot needs (width, headroom) or may climb (step) there (m)."""
    text: str
    """One clause for an error line: 'the gap at (2.61, 0.52) m is 0.30 m wide where go1
    needs 0.35 m'."""


def _relaxations(params: Standability) -> list[tuple[str, Standability]]:
    return [
        ("width", replace(params, body_radius=0.0)),
        ("headroom", replace(params, h_min=0.0, clearance=0.0)),
        ("step", replace(params, rise=None if params.rise is None else 1e3,
                         h_max=params.h_max + STRETCH)),
    ]  # fmt: skip


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Index runs where `mask` is True."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)


def _clause(cause: str, p: np.ndarray, measured: float, needs: BodyNeeds) -> str:
    at = f"({p[0]:.2f}, {p[1]:.2f}) m"
    if cause == "width" and not measured < needs.width:
        # The chord through one cell can miss the throat's own (up to about a voxel).
        return (
            f"the gap at {at} is about {measured:.2f} m wide across, but its voxels leave "
            f"{needs.name} less than the {needs.width:.2f} m it needs (its body is "
            f"{needs.body_width:.2f} m wide, rounded up to whole voxels)"
        )
    if cause == "width":
        body = f"its body is {needs.body_width:.2f} m wide, rounded up to whole voxels"
        return (
            f"the gap at {at} is {measured:.2f} m wide where {needs.name} needs "
            f"{needs.width:.2f} m ({body})"
        )
    if cause == "headroom":
        return (
            f"the opening at {at} has {measured:.2f} m of headroom where {needs.name} needs "
            f"{needs.headroom:.2f} m"
        )
    return (
        f"the step at {at} is {measured:.2f} m high where {needs.name} climbs at most "
        f"{needs.step:.2f} m"
    )


def _fails(cause: str, prof, sel: np.ndarray, needs: BodyNeeds) -> tuple[int, float] | None:
    """The worst cell of `sel` for `cause` and its value, if it fails the need there."""
    if cause == "width":
        values, bad = prof.width[sel], prof.width[sel] < needs.width - 1e-9
        pick = np.argmin(np.where(np.isfinite(values), values, np.inf))
    elif cause == "headroom":
        values = np.where(np.isnan(prof.headroom[sel]), np.inf, prof.headroom[sel])
        bad = values < needs.headroom - 1e-9
        pick = np.argmin(values)
    else:
        values, bad = prof.step[sel], prof.step[sel] > needs.step + 1e-9
        pick = np.argmax(values)
    if not bad.any():
        return None
    return int(sel[pick]), float(values[pick])


_PLACE = re.compile(r"the (?:gap|opening|step) at \((-?[0-9.]+), (-?[0-9.]+)\) m")


def place_in(text: str) -> tuple[float, float] | None:
    """(x, y) m of the place a separation clause in `text` names (an error line), if any:
    front ends that only hold the line put their marker there."""
    m = _PLACE.search(text or "")
    return None if m is None else (float(m.group(1)), float(m.group(2)))


def separation(
    occupied: np.ndarray,
    spec: GridSpec,
    params: Standability,
    standable: np.ndarray,
    start,
    goal,
    needs: BodyNeeds,
) -> Separation:
    """Why no path joins `start` and `goal` (standable cells) on `standable`, the map of
    `params` on `occupied`."""
    start, goal = tuple(int(v) for v in start), tuple(int(v) for v in goal)
    found = None
    for cause, relaxed_params in _relaxations(params):
        relaxed = standable_cells(occupied, spec, relaxed_params)
        relaxed[start] = relaxed[goal] = True
        try:
            path = grid_astar(relaxed, start, goal).cells
        except NoPathError:
            continue
        closed = ~standable[tuple(np.asarray(path).T)]
        runs = _runs(closed)
        if not runs:
            continue
        prof = profile(occupied, spec, params, path)
        for run in runs:
            # The cells the real rule closes, and two on each side (a step is where the
            # support changes, which may be just outside them).
            sel = np.arange(max(run[0] - 2, 0), min(run[-1] + 3, len(path)))
            # Measure every criterion at the place: the relaxation found it, the numbers
            # say what closes it.
            for what in ("width", "headroom", "step"):
                hit = _fails(what, prof, sel, needs)
                if hit is not None:
                    i, value = hit
                    need = {"width": needs.width, "headroom": needs.headroom}.get(what, needs.step)
                    p = prof.points[i]
                    return Separation(what, p, value, need, _clause(what, p, value, needs))
        if found is None:
            # Relaxing `cause` joins them but no measurement fails (the rule's rounding):
            # name the relaxed criterion at the first closed place.
            i = int(runs[0][len(runs[0]) // 2])
            p = prof.points[i]
            value = {"width": prof.width, "headroom": prof.headroom}.get(cause, prof.step)[i]
            need = {"width": needs.width, "headroom": needs.headroom}.get(cause, needs.step)
            found = Separation(cause, p, float(value), need, _clause(cause, p, value, needs))
    if found is not None:
        return found
    return Separation(
        "closed", None, math.nan, math.nan,
        f"no single relaxation of width, headroom or step joins them for {needs.name} "
        "(closed off, or several things at once)",
    )  # fmt: skip


__all__ = ["Separation", "place_in", "separation"]
