"""Why a start pose is refused: the one line `LocalPlanner.initial_state` raises when the
robot cannot stand there, named by the validity rule that failed and, for a contact, the
deepest one (so that a bump in a scan's floor reads as one)."""

from __future__ import annotations

from ..errors import InvalidPoseError
from .reasons import Reason
from .validity import Verdict

_START_FAILURES = {
    Reason.COLLISION: "the robot collides there",
    Reason.FOOT: "a foot stands against a riser, wall or edge there",
    Reason.SELF_COLLISION: "the legs touch each other or the trunk there",
    Reason.BALANCE: "the robot would tip over there",
}
"""What a failed start state says, by the rule that failed (else: the legs cannot reach)."""


def start_refused(where: str, v: Verdict, band: tuple[float, float]) -> InvalidPoseError:
    """The error for a start state at `where` that failed with `v`; `band`: the robot's trunk
    height band (m), which a start the legs cannot reach from is out of."""
    why = _START_FAILURES.get(v.reason)
    if why is not None:
        return InvalidPoseError(f"{where}: {why}{_touching(v)}")
    return InvalidPoseError(
        f"{where}: the legs cannot reach the ground from there "
        f"(trunk height band {band[0]:.2f}..{band[1]:.2f} m)"
    )


def _touching(v: Verdict) -> str:
    """' (RR_calf touches the scene at z = 0.028 m, 3 mm deep)': the deepest contact."""
    if not v.contacts:
        return ""
    c = max(v.contacts, key=lambda c: c.depth)
    what = "the scene" if c.obstacle is None else f"obstacle {c.obstacle}"
    return f" ({c.link} touches {what} at z = {c.point[2]:.3f} m, {1000 * c.depth:.0f} mm deep)"


__all__ = ["start_refused"]
