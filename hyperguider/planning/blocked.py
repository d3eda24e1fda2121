"""The heading-aware global search's "the body fits nowhere on the way" as an impassable verdict.

When the cells join start and goal but the body's footprint fits at no heading along any way
(`heading_astar.BodyBlockedError`), the answer is known before a single local state: the
operator should get it the way learning's verdict reaches them (`learning_rule.Impassable`: a
marker at the place, one line in the status, XR's status message), not as a bare error. The
place is the narrowest one on the way the body disk would take, measured on the map."""

from __future__ import annotations

import math

import numpy as np

from .learning_rule import Impassable
from .local_types import LocalResult, RobotState
from .passability import BodyNeeds, Passage
from .reasons import StopReason


def blocked_verdict(passage: Passage | None, needs: BodyNeeds, headings: int) -> Impassable | None:
    """The verdict for a body that fits at none of `headings` headings along the disk's way,
    whose narrowest place is `passage` (None: nothing measured, no place to name, no verdict:
    the error stays an error). The cause is the size the measurement falls short of ('width',
    'turn', 'headroom'); where it falls short of none, 'body', and the line says so rather
    than claim a size."""
    if passage is None:
        return None
    how = f"the body fits at none of {headings} headings"
    p = np.asarray(passage.position, dtype=float)
    where = f"no way through at ({p[0]:.2f}, {p[1]:.2f}) m"
    w = passage.width
    width = "open" if not math.isfinite(w) else f"{w:.2f} m"
    if w < needs.width:
        cause, need, what = "width", needs.width, "to pass"
    elif w < needs.turn:
        cause, need, what = "turn", needs.turn, "to turn"
    elif passage.headroom < needs.headroom:
        text = (
            f"{where}: headroom {passage.headroom:.2f} m where {needs.name} needs "
            f"{needs.headroom:.2f} m ({how})"
        )
        return Impassable(p, "headroom", w, needs.headroom, text)
    else:
        text = (
            f"{where}: free width {width} ({needs.name} needs {needs.width:.2f} m to pass, "
            f"{needs.turn:.2f} m to turn), yet {how} on any way through"
        )
        return Impassable(p, "body", w, math.nan, text)
    text = f"{where}: free width {width} where {needs.name} needs {need:.2f} m {what} ({how})"
    return Impassable(p, cause, w, need, text)


__all__ = ["blocked_verdict"]


def blocked_result(start: RobotState, verdict: Impassable, time_s: float) -> LocalResult:
    """The iteration the heading-aware global search ended at its first request: the body
    fits nowhere on the way, so the verdict stands at once, after one request and one state."""
    return LocalResult(
        states=[start], requests=1, reached_goal=False, global_plan=None,
        partial_reason=verdict.text, stop_reason=StopReason.IMPASSABLE, time_s=time_s,
        impassable=verdict,
    )  # fmt: skip
