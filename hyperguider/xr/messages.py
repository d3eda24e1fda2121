"""The XR bridge's server → client text messages as msgspec Structs (docs/xr-protocol.md).

Client messages were already typed (`protocol.ClientMessage`); these are the other direction,
so what the bridge sends is declared once, encoded by msgspec, and its JSON Schema is generated
from the same classes into the protocol document (`python -m hyperguider.xr.schema`).
Binary frames (scene, results, weights) keep their header + arrays layout (`protocol.binary`).
"""

from __future__ import annotations

import msgspec

from ..planning.reasons import StopReason
from ..session.jobs import Status

Vec3 = tuple[float, float, float]


class _Out(msgspec.Struct, tag_field="type", frozen=True, forbid_unknown_fields=True):
    """A text frame the bridge sends; `type` is its tag."""


class Hello(_Out, tag="hello", frozen=True):
    protocol: int
    """`protocol.PROTOCOL`: the client refuses to go on with another number."""
    epoch: int
    """Counts session swaps (a new scene, robot or voxel size on the desktop)."""
    version: int


class PoseView(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    position: Vec3
    yaw: float


class ObstacleView(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    id: int
    """The session's obstacle id, the one `move_obstacle` and friends name."""
    center: Vec3
    size: Vec3
    yaw: float


class WaypointView(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    id: int
    position: Vec3


class StateUpdate(_Out, tag="state", frozen=True):
    version: int
    start: PoseView
    goal: PoseView
    obstacles: list[ObstacleView]
    waypoints: list[WaypointView]


class IterationRow(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    index: int
    time_s: float
    states: int
    requests: int
    length_m: float
    reached_goal: bool
    partial_reason: str
    """The operator's sentence for why the goal was not reached ('' when it was)."""
    stop_reason: StopReason = StopReason.REACHED
    """Why the iteration ended, as a name a client may branch on."""


class LocalCounts(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    states: int
    requests: int


class StatusUpdate(_Out, tag="status", frozen=True):
    version: int
    status: Status
    detail: str
    row: IterationRow | None
    progress: LocalCounts | None
    iterations: int


class Ack(_Out, tag="ack", frozen=True):
    ref: int | None
    what: str
    """The acknowledged message's type."""
    result: int | bool | None
    """A new obstacle or waypoint id, undo/redo's bool, or null."""
    version: int


class ErrorReply(_Out, tag="error", frozen=True):
    ref: int | None
    """The refused message's id, null when it could not be parsed."""
    message: str


class Notice(_Out, tag="notice", frozen=True):
    version: int
    message: str


class Pong(_Out, tag="pong", frozen=True):
    ref: int | None
    t: float
    server_ms: float


ServerMessage = Hello | StateUpdate | StatusUpdate | Ack | ErrorReply | Notice | Pong

_ENCODER = msgspec.json.Encoder()


def encode(message: ServerMessage) -> str:
    """One text frame."""
    return _ENCODER.encode(message).decode()


def decode(data: str | bytes) -> ServerMessage:
    """The inverse of `encode`, checked against the Structs (tests and clients in Python)."""
    return msgspec.json.decode(data, type=ServerMessage)


__all__ = [
    "Ack",
    "ErrorReply",
    "Hello",
    "IterationRow",
    "LocalCounts",
    "Notice",
    "ObstacleView",
    "Pong",
    "PoseView",
    "ServerMessage",
    "StateUpdate",
    "StatusUpdate",
    "WaypointView",
    "decode",
    "encode",
]
