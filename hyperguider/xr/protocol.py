"""The XR bridge's wire protocol (docs/xr-protocol.md): typed client messages and binary frames.

Client → server messages are JSON text frames decoded into msgspec Structs (tagged by `type`,
unknown fields refused), then range-checked here, so the bridge only ever calls Session edits
with finite, bounded numbers. Server → client text messages are Structs too (`messages`);
updates carrying arrays are binary frames:
a little-endian uint32 header length, a JSON header, then the arrays, each 4-byte aligned.
"""

from __future__ import annotations

import json
import math

import msgspec
import numpy as np

from ..session.state import MAX_COORDINATE

PROTOCOL = 1
"""Bumped whenever a message changes incompatibly; the client refuses another number."""

MAX_MESSAGE_BYTES = 16 * 1024
"""Client messages are small edits; anything bigger is refused by the websocket layer."""

MAX_SIZE = 50.0
"""Largest box edge (m) the headset may ask for."""

MAX_YAW = 1000.0
"""|yaw| bound (rad): finite and not absurd; the Session wraps nothing, so keep it sane."""

MAX_ITERATIONS = 100

Vec3 = tuple[float, float, float]


class ProtocolError(ValueError):
    """A client message that is malformed, unknown or out of range (answered with `error`)."""


class _Msg(msgspec.Struct, tag_field="type", forbid_unknown_fields=True, frozen=True):
    id: int | None = None
    """Optional client sequence number, echoed in the `ack` or `error` answer."""


class SetStart(_Msg, tag="set_start", frozen=True):
    position: Vec3 = (0.0, 0.0, 0.0)
    yaw: float | None = None


class SetGoal(_Msg, tag="set_goal", frozen=True):
    position: Vec3 = (0.0, 0.0, 0.0)
    yaw: float | None = None


class AddObstacle(_Msg, tag="add_obstacle", frozen=True):
    center: Vec3 = (0.0, 0.0, 0.0)
    size: Vec3 = (0.3, 0.3, 0.3)
    yaw: float = 0.0


class MoveObstacle(_Msg, tag="move_obstacle", frozen=True):
    obstacle: int = -1
    center: Vec3 = (0.0, 0.0, 0.0)
    yaw: float | None = None
    preview: bool = False
    """A drag in progress: plan only the global path with the box there (no edit, no undo
    entry, no learning); the release sends the same message without it."""


class ResizeObstacle(_Msg, tag="resize_obstacle", frozen=True):
    obstacle: int = -1
    size: Vec3 = (0.3, 0.3, 0.3)


class RemoveObstacle(_Msg, tag="remove_obstacle", frozen=True):
    obstacle: int = -1


class AddWaypoint(_Msg, tag="add_waypoint", frozen=True):
    position: Vec3 = (0.0, 0.0, 0.0)
    index: int | None = None


class MoveWaypoint(_Msg, tag="move_waypoint", frozen=True):
    waypoint: int = -1
    position: Vec3 = (0.0, 0.0, 0.0)
    preview: bool = False
    """As MoveObstacle.preview."""


class RemoveWaypoint(_Msg, tag="remove_waypoint", frozen=True):
    waypoint: int = -1


class Learn(_Msg, tag="learn", frozen=True):
    max_iterations: int = 10


class Iterate(_Msg, tag="iterate", frozen=True):
    pass


class Plan(_Msg, tag="plan", frozen=True):
    pass


class Undo(_Msg, tag="undo", frozen=True):
    pass


class Redo(_Msg, tag="redo", frozen=True):
    pass


class Ping(_Msg, tag="ping", frozen=True):
    t: float = 0.0
    """Client clock (ms), echoed in `pong`."""


ClientMessage = (
    SetStart
    | SetGoal
    | AddObstacle
    | MoveObstacle
    | ResizeObstacle
    | RemoveObstacle
    | AddWaypoint
    | MoveWaypoint
    | RemoveWaypoint
    | Learn
    | Iterate
    | Plan
    | Undo
    | Redo
    | Ping
)

_DECODER = msgspec.json.Decoder(ClientMessage)
_ID_LIMIT = 2**31


def _finite(name: str, v: float, bound: float) -> None:
    if not math.isfinite(v) or abs(v) > bound:
        raise ProtocolError(f"{name} must be finite with |{name}| <= {bound:g}, got {v!r}")


def _check_id(name: str, v: int | None, lo: int = 0) -> None:
    if v is not None and not (lo <= v < _ID_LIMIT):
        raise ProtocolError(f"{name} must be an integer in {lo}..{_ID_LIMIT - 1}, got {v}")


def decode(data: str | bytes) -> ClientMessage:
    """One validated client message; ProtocolError (one line) for anything else."""
    if isinstance(data, str):
        data = data.encode("utf-8", "replace")
    if len(data) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {len(data)} bytes exceeds {MAX_MESSAGE_BYTES}")
    try:
        msg = _DECODER.decode(data)
    except msgspec.ValidationError as exc:
        raise ProtocolError(f"invalid message: {exc}") from None
    except msgspec.DecodeError as exc:
        raise ProtocolError(f"malformed JSON: {exc}") from None
    _check_id("id", msg.id, lo=-_ID_LIMIT)
    for field in msg.__struct_fields__:
        value = getattr(msg, field)
        if field in ("position", "center"):
            for k, v in zip("xyz", value, strict=True):
                _finite(f"{field}.{k}", v, MAX_COORDINATE)
        elif field == "size":
            for k, v in zip("xyz", value, strict=True):
                if not (math.isfinite(v) and 0.0 < v <= MAX_SIZE):
                    raise ProtocolError(f"size.{k} must be in (0, {MAX_SIZE:g}] m, got {v!r}")
        elif field == "yaw" and value is not None:
            _finite("yaw", value, MAX_YAW)
        elif field in ("obstacle", "waypoint", "index"):
            _check_id(field, value)
        elif field == "max_iterations" and not (1 <= value <= MAX_ITERATIONS):
            raise ProtocolError(f"max_iterations must be in 1..{MAX_ITERATIONS}, got {value}")
        elif field == "t":
            _finite("t", value, 1e15)
    return msg


def message_type(msg: ClientMessage) -> str:
    return str(type(msg).__struct_config__.tag)


# ====================================================================== server → client
# (text frames: `messages.ServerMessage`)
def binary(kind: str, arrays: dict[str, np.ndarray], **fields) -> bytes:
    """A binary frame: uint32 LE header length, JSON header, then 4-byte-aligned arrays.

    The header lists every array as {name, dtype, shape, offset, nbytes}; offsets count from the
    start of the frame, so a client views each as a typed array without copying."""
    metas: list[dict[str, object]] = []
    blobs: list[bytes] = []
    for name, arr in arrays.items():
        a = np.ascontiguousarray(arr)
        if a.dtype.kind == "f":
            a = a.astype("<f4", copy=False)
        elif a.dtype == np.bool_:
            a = a.astype("u1")
        elif a.dtype.kind in "iu" and a.dtype.itemsize > 4:
            a = a.astype("<i4" if a.dtype.kind == "i" else "<u4")
        metas.append({"name": name, "dtype": a.dtype.str.lstrip("<|="), "shape": list(a.shape)})
        blobs.append(a.tobytes())
    header = {"type": kind, **fields, "arrays": metas}
    # Offsets depend on the header's length, which depends on the offsets: iterate to a fix point.
    offsets = [0] * len(blobs)
    for _ in range(4):
        for m, off, b in zip(metas, offsets, blobs, strict=True):
            m["offset"], m["nbytes"] = off, len(b)
        raw = json.dumps(header, allow_nan=False, separators=(",", ":")).encode()
        pos = _align(4 + len(raw) + 16)  # slack so the header may grow without moving data
        new = []
        for b in blobs:
            new.append(pos)
            pos = _align(pos + len(b))
        if new == offsets:
            break
        offsets = new
    out = bytearray(offsets[-1] + len(blobs[-1]) if blobs else 4 + len(raw))
    out[0:4] = len(raw).to_bytes(4, "little")
    out[4 : 4 + len(raw)] = raw
    for off, b in zip(offsets, blobs, strict=True):
        out[off : off + len(b)] = b
    return bytes(out)


def _align(n: int) -> int:
    return (n + 3) & ~3


def decode_binary(frame: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    """The inverse of `binary` (tests and benchmarks read frames with it)."""
    n = int.from_bytes(frame[0:4], "little")
    header = json.loads(frame[4 : 4 + n])
    arrays = {}
    for m in header.pop("arrays"):
        count = int(np.prod(m["shape"]))
        dtype = np.dtype(m["dtype"]).newbyteorder("<")
        arrays[m["name"]] = np.frombuffer(
            frame, dtype=dtype, count=count, offset=m["offset"]
        ).reshape(m["shape"])
    return header, arrays
