"""A websocket client that talks to a viser server the way the browser does, and the load harness
that drives an OperatorApp with several of them (tests/test_load.py, benchmarks/soak_server.py).

The browser's side of the protocol (viser 1.1.1, client/src/WebsocketClientWorker.ts,
SceneTree.tsx, components/Button.tsx):
- connect with the websocket subprotocol ``viser-v<viser version>`` (other versions are closed
  with code 1002);
- every frame from the server is ``[u64 msgpack size][u64 zstd size][zstd(msgpack {"messages":
  [...], "timestampSec", "binaryBufferLengths"})]`` followed by the raw arrays, each 8-byte
  aligned; arrays inside messages are ``{"__binary_index": i, "dtype": "<f4"}`` placeholders;
- every message to the server is one plain msgpack map: the message dataclass's fields plus
  ``"type"`` (its class name);
- the server counts a client as connected (GUI callbacks get a client) only after its first
  ``ViewerCameraMessage``;
- a gizmo drag is ``TransformControlsDragStartMessage``, ``TransformControlsUpdateMessage``s
  (the browser throttles them to one per 50 ms) and ``TransformControlsDragEndMessage``, each
  echoing the gizmo's ``owner`` ("" for the server's scene); a button click is
  ``GuiUpdateMessage {uuid, updates: {value: True}}``.

Loopback only; every loop here is bounded and every wait has a timeout.
"""

from __future__ import annotations

import asyncio
import datetime
import logging
import math
import os
import platform
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import msgspec.msgpack
import numpy as np
import viser
import websockets
import websockets.asyncio.client
import zstandard

SUBPROTOCOL = f"viser-v{viser.__version__}"

_DTYPES = {"<f2", "<f4", "<f8", "|u1", "<u2", "<u4", "|i1", "<i2", "<i4"}


# ====================================================================== wire format
def decode_frame(frame: bytes) -> list[dict]:
    """The messages of one server frame, arrays as numpy views into `frame`."""
    if len(frame) < 16:
        raise ValueError(f"viser frame of {len(frame)} bytes is shorter than its header")
    size = int.from_bytes(frame[0:8], "little")
    csize = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + csize], max_output_size=size)
    data = msgspec.msgpack.decode(inner)
    lengths = data.get("binaryBufferLengths") or ()
    offsets = []
    at = 16 + csize
    for n in lengths:
        at += (8 - at % 8) % 8
        offsets.append(at)
        at += n
    messages = data["messages"]
    if lengths:
        for m in messages:
            _replace_placeholders(m, frame, offsets, lengths)
    return messages


def _replace_placeholders(obj, frame: bytes, offsets, lengths):
    if isinstance(obj, dict):
        if "__binary_index" in obj and "dtype" in obj and obj["dtype"] in _DTYPES:
            i = obj["__binary_index"]
            dt = np.dtype(obj["dtype"])
            return np.frombuffer(frame, dt, lengths[i] // dt.itemsize, offsets[i])
        for k, v in obj.items():
            obj[k] = _replace_placeholders(v, frame, offsets, lengths)
    elif isinstance(obj, list):
        for k, v in enumerate(obj):
            obj[k] = _replace_placeholders(v, frame, offsets, lengths)
    return obj


def encode(message: dict) -> bytes:
    """One client → server message, as the browser's `msgpack.encode(message)` writes it."""
    return msgspec.msgpack.encode(message)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def look_at_wxyz(position, look_at) -> tuple[float, float, float, float]:
    """An OpenCV-convention camera orientation (+z forward, -y up ≈ world +z) for the camera
    message (viser only stores it; the app reads position and look_at)."""
    f = np.asarray(look_at, float) - np.asarray(position, float)
    f /= np.linalg.norm(f)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1, 0, 0])
    down = np.cross(f, right)
    import viser.transforms as vtf

    return tuple(float(v) for v in vtf.SO3.from_matrix(np.column_stack([right, down, f])).wxyz)


# ====================================================================== the client
class ViserWsClient:
    """One fake browser tab: connects, announces a camera, keeps reading (as a browser must, or
    the server's send buffer for it grows), tracks the gizmos, buttons and line segments it
    was sent, and sends drags and clicks."""

    def __init__(self, ws, camera: tuple) -> None:
        self.ws = ws
        self.camera = camera
        self.gizmos: dict[str, str] = {}
        """Transform-control name → owner, as the server created them (removed ones dropped)."""
        self.buttons: dict[str, str] = {}
        """Button label → GUI uuid."""
        self.lines: dict[str, np.ndarray] = {}
        """Line-segment node name → its (N, 2, 3) float32 points as last sent."""
        self.frames = 0
        self.bytes_in = 0
        self.sent = 0
        self.types: Counter = Counter()
        self.replayed = asyncio.Event()
        self.closed_reason: str | None = None
        self._changed = asyncio.Event()
        self._reader = asyncio.get_running_loop().create_task(self._read())

    @classmethod
    async def connect(
        cls, url: str, *, camera: tuple | None = None, timeout: float = 20.0, ssl=None
    ) -> ViserWsClient:
        """Open a connection like the browser (subprotocol, then a camera message) and wait until
        the server replayed its scene to it. `ssl`: the client TLS context for a wss:// URL."""
        ws_url = url.replace("http://", "ws://").replace("https://", "wss://")
        if not ws_url.startswith(("ws://127.", "ws://localhost", "wss://127.", "wss://localhost")):
            raise ValueError(f"the load client is for loopback servers only, got {url}")
        ws = await websockets.asyncio.client.connect(
            ws_url,
            subprotocols=[websockets.Subprotocol(SUBPROTOCOL)],
            max_size=None,
            compression=None,
            open_timeout=timeout,
            ssl=ssl,
        )
        position, look_at = camera or ((0.0, -3.0, 2.0), (0.0, 0.0, 0.0))
        client = cls(ws, (tuple(map(float, position)), tuple(map(float, look_at))))
        await client.send_camera()
        await asyncio.wait_for(client.replayed.wait(), timeout)
        return client

    async def _read(self) -> None:
        try:
            async for frame in self.ws:
                if not isinstance(frame, bytes):
                    continue
                self.frames += 1
                self.bytes_in += len(frame)
                for m in decode_frame(frame):
                    self._handle(m)
                self._changed.set()
        except websockets.exceptions.ConnectionClosed as exc:
            self.closed_reason = f"closed: {exc}"
        finally:
            if self.closed_reason is None:
                self.closed_reason = "closed"
            self._changed.set()

    def _handle(self, m: dict) -> None:
        t = m.get("type")
        self.types[t] += 1
        if t == "TransformControlsMessage":
            self.gizmos[m["name"]] = m.get("owner", "")
        elif t == "RemoveSceneNodeMessage":
            name = m["name"]
            for table in (self.gizmos, self.lines):
                for k in [k for k in table if k == name or k.startswith(name.rstrip("/") + "/")]:
                    del table[k]
        elif t == "LineSegmentsMessage":
            pts = m["props"]["points"]
            self.lines[m["name"]] = np.array(pts, dtype=np.float32).reshape(-1, 2, 3)
        elif t in ("GuiButtonMessage",):
            self.buttons[m["props"]["label"]] = m["uuid"]
        elif t == "GuiRemoveMessage":
            for k in [k for k, v in self.buttons.items() if v == m.get("uuid")]:
                del self.buttons[k]
        elif t == "ReplayDoneMessage":
            self.replayed.set()

    async def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Wait until `predicate()` holds for what this client was sent."""
        deadline = time.monotonic() + timeout
        while not predicate():
            left = deadline - time.monotonic()
            if left <= 0 or self.closed_reason is not None:
                return predicate()
            self._changed.clear()
            try:
                await asyncio.wait_for(self._changed.wait(), min(left, 0.5))
            except TimeoutError:
                pass
        return True

    async def send(self, message: dict) -> None:
        await self.ws.send(encode(message))
        self.sent += 1

    async def send_camera(self) -> None:
        position, look_at = self.camera
        await self.send(
            {
                "type": "ViewerCameraMessage",
                "wxyz": look_at_wxyz(position, look_at),
                "position": position,
                "fov": 0.9,
                "near": 0.01,
                "far": 1000.0,
                "image_height": 720,
                "image_width": 1280,
                "look_at": look_at,
                "up_direction": (0.0, 0.0, 1.0),
            }
        )

    async def drag(self, name: str, position=None, wxyz=None, phase: str = "update") -> None:
        """One drag message for gizmo `name`: phase start, update (needs a pose) or end."""
        owner = self.gizmos.get(name, "")
        if phase == "start":
            msg = {"type": "TransformControlsDragStartMessage", "name": name, "owner": owner}
        elif phase == "end":
            msg = {"type": "TransformControlsDragEndMessage", "name": name, "owner": owner}
        else:
            msg = {
                "type": "TransformControlsUpdateMessage",
                "name": name,
                "wxyz": tuple(float(v) for v in wxyz),
                "position": tuple(float(v) for v in position),
                "owner": owner,
            }
        await self.send(msg)

    async def drag_to(self, name: str, position, wxyz) -> None:
        """A whole (one-step) drag: start, one update, end."""
        await self.drag(name, phase="start")
        await self.drag(name, position, wxyz)
        await self.drag(name, phase="end")

    async def click(self, label: str) -> None:
        uuid = self.buttons.get(label)
        if uuid is None:
            raise KeyError(f"no button {label!r} (have {sorted(self.buttons)})")
        await self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": True}})

    async def close(self) -> None:
        await self.ws.close()
        try:
            await asyncio.wait_for(self._reader, 5)
        except (TimeoutError, asyncio.CancelledError):
            self._reader.cancel()


# ====================================================================== what the server logs
class ErrorMonitor:
    """Collects what would otherwise scroll by: ERROR log records of any logger, uncaught
    thread exceptions, unraisable exceptions, and tracebacks printed to stderr (viser reports
    failed callbacks that way). Use as a context manager."""

    _MARKERS = ("Traceback (most recent call last)", "failed with exception", "Task was cancelled")

    def __init__(self) -> None:
        self.errors: list[str] = []
        self._lock = threading.Lock()

    def _add(self, text: str) -> None:
        with self._lock:
            if len(self.errors) < 200:
                self.errors.append(text[:2000])

    def __enter__(self) -> ErrorMonitor:
        monitor = self

        class _Handler(logging.Handler):
            def emit(self, record: logging.LogRecord) -> None:
                text = f"{record.name}: {record.getMessage()}"
                if record.exc_info and record.exc_info[1] is not None:
                    text += f" [{type(record.exc_info[1]).__name__}: {record.exc_info[1]}]"
                monitor._add(text)

        class _Tee:
            def __init__(self, inner) -> None:
                self.inner = inner

            def write(self, s: str) -> int:
                if any(k in s for k in ErrorMonitor._MARKERS):
                    monitor._add(f"stderr: {s.strip()}")
                return self.inner.write(s)

            def __getattr__(self, name):
                return getattr(self.inner, name)

        self._handler = _Handler(logging.ERROR)
        logging.getLogger().addHandler(self._handler)
        self._old_thread_hook = threading.excepthook
        self._old_unraisable = sys.unraisablehook
        self._old_stderr = sys.stderr

        def thread_hook(args) -> None:
            monitor._add(
                f"thread {getattr(args.thread, 'name', '?')}: {args.exc_type.__name__}: "
                f"{args.exc_value}"
            )
            self._old_thread_hook(args)

        def unraisable(args) -> None:
            monitor._add(f"unraisable: {args.exc_type.__name__}: {args.exc_value}")
            self._old_unraisable(args)

        threading.excepthook = thread_hook
        sys.unraisablehook = unraisable
        sys.stderr = _Tee(sys.stderr)
        return self

    def __exit__(self, *exc) -> None:
        logging.getLogger().removeHandler(self._handler)
        threading.excepthook = self._old_thread_hook
        sys.unraisablehook = self._old_unraisable
        sys.stderr = self._old_stderr


def rss_mb() -> float:
    """This process's resident memory (MiB), from /proc (Linux) or getrusage's peak."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores"


# ====================================================================== the load
@dataclass
class LoadReport:
    """What one load run measured."""

    scene: str
    clients: int
    edits: int
    """Gizmo pose updates sent by all clients (drag start/end messages not counted)."""
    garbage: int
    """Of those, how many carried NaN/inf/huge values, a zero quaternion, a pose outside the
    map or inside geometry, or an unknown gizmo name."""
    messages: int
    """All gizmo messages sent (updates + drag starts + drag ends)."""
    seconds: float
    """From the first to the last message sent."""
    handled: int
    """Gizmo messages for known gizmos that the server's callbacks saw."""
    expected: int
    """Gizmo messages for known gizmos that were sent."""
    drain_s: float
    """From the last message sent until the server had handled all of them."""
    behind_s: float
    """How far the senders fell behind their schedule at worst."""
    versions: int
    """Edit-state versions the session went through during the run."""
    replanned: int
    """Versions that got a first global plan before the next edit cancelled them."""
    latencies_s: np.ndarray = field(repr=False)
    """Edit applied → first GlobalPathReady of that version, per replanned version."""
    iterations: int
    """Versions whose planning iteration finished (result published)."""
    rss_before_mb: float
    rss_after_mb: float
    rss_peak_mb: float
    errors: list[str]
    settle_s: float = 0.0
    """After the last message: until the session was idle and its result drawn."""

    @property
    def edits_per_s(self) -> float:
        return self.edits / self.seconds if self.seconds > 0 else 0.0

    def latency_ms(self, q: float) -> float:
        if len(self.latencies_s) == 0:
            return float("nan")
        return float(np.percentile(self.latencies_s, q) * 1000)

    def summary(self) -> str:
        return (
            f"{self.scene}: {self.clients} clients sent {self.edits} edits ({self.garbage} "
            f"garbage, {self.messages} gizmo messages) in {self.seconds:.1f} s = "
            f"{self.edits_per_s:.0f} edits/s; server handled {self.handled}/{self.expected}, "
            f"drained {self.drain_s * 1000:.0f} ms after the last, senders at most "
            f"{self.behind_s * 1000:.0f} ms behind; {self.versions} edit versions, "
            f"{self.replanned} replanned, {self.iterations} iterations finished; replan latency "
            f"p50 {self.latency_ms(50):.0f} / p95 {self.latency_ms(95):.0f} / p99 "
            f"{self.latency_ms(99):.0f} ms; settled {self.settle_s:.1f} s after; RSS "
            f"{self.rss_before_mb:.0f} → {self.rss_after_mb:.0f} MiB (peak "
            f"{self.rss_peak_mb:.0f}); {len(self.errors)} errors"
        )

    HEADER = (
        "| date | machine | scene | clients | edits | edits/s | replan p50 / p95 / p99 (ms) "
        "| replanned / versions | RSS before → after (peak) MiB | exceptions |\n"
        "|---|---|---|---|---|---|---|---|---|---|"
    )

    def markdown_row(self) -> str:
        return (
            f"| {datetime.date.today().isoformat()} | {machine()} | {self.scene} | {self.clients} "
            f"| {self.edits} ({self.garbage} garbage) | {self.edits_per_s:.0f} "
            f"| {self.latency_ms(50):.0f} / {self.latency_ms(95):.0f} / "
            f"{self.latency_ms(99):.0f} | {self.replanned} / {self.versions} "
            f"| {self.rss_before_mb:.0f} → {self.rss_after_mb:.0f} ({self.rss_peak_mb:.0f}) "
            f"| {len(self.errors)} |"
        )


class _Regions:
    """Where random edits put things: near the scene's start and goal, boxes on the ground
    between them (so that most edits are valid and the path stays plannable)."""

    def __init__(self, session, box_size: float = 0.3) -> None:
        st = session.state
        self.start = np.asarray(st.start.position, float)
        self.goal = np.asarray(st.goal.position, float)
        self.spread = 0.25
        mesh = session.world.mesh
        lo, hi = session.scene.bounds()
        rng = np.random.default_rng(12345)
        t = rng.uniform(0.3, 0.7, 400)
        along = self.start[:2] + t[:, None] * (self.goal[:2] - self.start[:2])
        d = self.goal[:2] - self.start[:2]
        side = np.array([-d[1], d[0]]) / max(1e-9, float(np.linalg.norm(d)))
        lateral = rng.uniform(-0.6, 0.6, 400)
        xy = along + lateral[:, None] * side
        origins = np.column_stack([xy, np.full(len(xy), hi[2] + 1.0)])
        dirs = np.tile([0.0, 0.0, -1.0], (len(xy), 1))
        hits, rays, _ = mesh.ray.intersects_location(origins, dirs)
        top = np.full(len(xy), -np.inf)
        np.maximum.at(top, rays, hits[:, 2])
        ok = np.isfinite(top)
        self.boxes = np.column_stack([xy[ok], top[ok] + box_size / 2 + 1e-3])
        if not len(self.boxes):
            raise RuntimeError("no ground between start and goal for the load's boxes")
        # Spots far from the start-goal line, 0.45 m apart: where the final check parks boxes.
        self.aside: list[np.ndarray] = []
        for i in np.argsort(-np.abs(lateral[ok])):
            p = self.boxes[i]
            if all(np.linalg.norm(p[:2] - q[:2]) > 0.45 for q in self.aside):
                self.aside.append(p.copy())

    def pose(self, rng, key: str) -> tuple[np.ndarray, tuple]:
        yaw = float(rng.uniform(-math.pi, math.pi))
        if key.startswith("/edit/obstacles/"):
            return self.boxes[rng.integers(len(self.boxes))].copy(), yaw_quaternion(yaw)
        base = self.start if key == "/edit/start" else self.goal
        p = base.copy()
        p[:2] += rng.uniform(-self.spread, self.spread, 2)
        return p, yaw_quaternion(yaw)


def _garbage(rng, pos: np.ndarray, wxyz, session) -> tuple[str | None, tuple, tuple]:
    """A bad version of a pose (what a broken or hostile client could send)."""
    kind = int(rng.integers(8))
    pos = [float(v) for v in pos]
    wxyz = list(wxyz)
    name = None
    if kind == 0:
        pos[int(rng.integers(3))] = float("nan")
    elif kind == 1:
        pos[int(rng.integers(3))] = float(rng.choice([np.inf, -np.inf]))
    elif kind == 2:
        pos[0] = 1e300
    elif kind == 3:
        wxyz = [0.0, 0.0, 0.0, 0.0]
    elif kind == 4:
        wxyz = [float("nan"), 0.0, 0.0, 1.0]
    elif kind == 5:
        lo, hi = session.scene.bounds()
        pos = [float(hi[0] + 50.0), pos[1], pos[2]]
    elif kind == 6:
        m = session.scene.meshes[-1].mesh if session.scene.meshes else None
        if m is not None:
            pos = [float(v) for v in m.bounds.mean(axis=0)]  # inside (or on) some geometry
        wxyz = [float(v) * 1e6 for v in wxyz]  # unnormalised
    else:
        name = "/edit/no-such-gizmo"
    return name, tuple(pos), tuple(wxyz)


async def _burst(clients, keys, regions, session, edits, seconds, garbage, seed, stats) -> None:
    """Each client sends `edits` pose updates, paced evenly over `seconds`, grouped into drags
    of 1..25 updates on one gizmo (start, updates, end); a fraction `garbage` is bad."""

    async def one(ci: int, c: ViserWsClient) -> None:
        rng = np.random.default_rng(seed * 1000 + ci)
        t0 = time.perf_counter()
        dt = seconds / max(1, edits)
        k = 0
        while k < edits:
            key = keys[int(rng.choice(len(keys), p=_key_weights(keys)))]
            n = int(min(edits - k, rng.integers(1, 26)))
            await c.drag(key, phase="start")
            stats["msgs"] += 1
            stats["known"] += 1
            for _ in range(n):
                wait = t0 + k * dt - time.perf_counter()
                if wait > 0:
                    await asyncio.sleep(wait)
                else:
                    stats["behind"] = max(stats["behind"], -wait)
                pos, wxyz = regions.pose(rng, key)
                name = key
                if rng.random() < garbage:
                    bad_name, pos, wxyz = _garbage(rng, pos, wxyz, session)
                    name = bad_name or key
                    stats["garbage"] += 1
                await c.drag(name, pos, wxyz)
                stats["msgs"] += 1
                stats["edits"] += 1
                stats["known"] += name in c.gizmos
                k += 1
            await c.drag(key, phase="end")
            stats["msgs"] += 1
            stats["known"] += 1
        stats["last_send"] = max(stats["last_send"], time.perf_counter())

    await asyncio.gather(*(one(i, c) for i, c in enumerate(clients)))


def _key_weights(keys) -> np.ndarray:
    w = np.array([0.35 if k == "/edit/goal" else 0.25 if k == "/edit/start" else 0.4 for k in keys])
    return w / w.sum()


@dataclass
class FinalCheck:
    """The final state's plan as drawn, and the same plan made headless from scratch."""

    version: int
    state: object
    drawn_version: int | None
    session_result: object
    first_global: np.ndarray | None
    """Cells of the first GlobalPathReady for the final version (the app's session)."""
    fresh_first_global: np.ndarray | None
    fresh_result: object
    fresh_failure: str | None
    session_failure: str | None
    client_global: np.ndarray | None
    """The /path/global segments the newly connected client was sent last."""
    weights_equal: bool
    """Whether the learned weights after the two plans are bit-identical (they need not be:
    coal's cached GJK guesses make contact points history-dependent in the last bits)."""
    weights: tuple = ()
    """(W position, W action, session's after, session's after, fresh after, fresh after)."""


def fresh_plan(session, state, position_weights, action_weights, timeout: float = 120.0):
    """Plan `state` once with the given learned weights in a brand-new headless Session on the
    same scene, robot and voxel size: (first global cells, result, failure message)."""
    from hyperguider.session import GlobalPathReady, PlanningFailed, Session

    fresh = Session(
        session.scene,
        session.robot.name,
        voxel_size=session.world.voxel_size,
        params=session.params,
        autoplan=False,
    )
    first: list[np.ndarray] = []
    failed: list[str] = []

    def on_event(ev) -> None:
        if isinstance(ev, GlobalPathReady) and ev.request == 1 and not first:
            first.append(np.asarray(ev.cells).copy())
        elif isinstance(ev, PlanningFailed):
            failed.append(ev.message)

    try:
        fresh.subscribe(on_event)
        fresh.set_weights(position_weights, action_weights)
        fresh.restore(state)
        fresh.plan()
        if not fresh.wait(timeout):
            raise TimeoutError(f"the fresh headless plan took over {timeout} s")
        return (
            first[0] if first else None,
            fresh.snapshot().result,
            failed[-1] if failed else None,
            fresh.position_weights,
            fresh.action_weights,
        )
    finally:
        fresh.close()


def run_load(
    app,
    *,
    clients: int = 3,
    edits: int = 1000,
    seconds: float = 10.0,
    garbage: float = 0.05,
    boxes: int = 3,
    seed: int = 0,
    rounds: int = 1,
    settle_timeout: float = 120.0,
    check_final: bool = True,
    progress: Callable[[str], None] | None = None,
) -> tuple[LoadReport, FinalCheck | None]:
    """Drive `app` (an OperatorApp on 127.0.0.1) with `clients` websocket clients sending
    `edits` random gizmo updates each per round, `rounds` times; then connect one more client,
    make two last edits (start, goal back to the scene's own) and compare what the app shows
    with a fresh headless plan. Returns (report, final check)."""
    return asyncio.run(
        _run_load(
            app,
            clients,
            edits,
            seconds,
            garbage,
            boxes,
            seed,
            rounds,
            settle_timeout,
            check_final,
            progress or (lambda s: None),
        )
    )


async def _run_load(
    app,
    n_clients,
    edits,
    seconds,
    garbage,
    boxes,
    seed,
    rounds,
    settle_timeout,
    check_final,
    say,
):
    from hyperguider.session import EditApplied, GlobalPathReady, IterationFinished

    session = app.session
    if not app.wait_drawn(settle_timeout):
        raise TimeoutError("the app did not settle before the load")
    regions = _Regions(session)
    mid = (regions.start + regions.goal) / 2
    camera = (tuple(mid + np.array([0.0, -2.5, 2.5])), tuple(mid))
    clients = [await ViserWsClient.connect(app.url, camera=camera) for _ in range(n_clients)]
    try:
        c0 = clients[0]
        ok = await c0.wait_for(lambda: "Add box" in c0.buttons, 20)
        assert ok, f"no 'Add box' button among {sorted(c0.buttons)}"
        have = len(session.state.obstacles)
        for _ in range(boxes):
            await c0.click("Add box")
            await asyncio.sleep(0.05)

        def box_names(c):
            return [k for k in c.gizmos if k.startswith("/edit/obstacles/")]

        for c in clients:
            ok = await c.wait_for(lambda c=c: len(box_names(c)) >= have + boxes, 30)
            assert ok, f"boxes did not appear: {box_names(c)}"
        await asyncio.to_thread(app.wait_drawn, settle_timeout)
        keys = ["/edit/start", "/edit/goal", *sorted(box_names(c0))]
        for k in keys:
            assert all(k in c.gizmos for c in clients), f"gizmo {k} missing on a client"

        # -------------------------------------------------------- server-side instruments
        handled = Counter()

        async def count(event) -> None:
            handled[event.phase] += 1

        for g in list(app.edit_layer.gizmos.values()):
            g.on_update(count)
        applied: dict[int, float] = {}
        first_plan: dict[int, float] = {}
        finished: set[int] = set()
        lock = threading.Lock()

        def on_event(ev) -> None:
            now = time.perf_counter()
            with lock:
                if isinstance(ev, EditApplied):
                    applied.setdefault(ev.version, now)
                elif isinstance(ev, GlobalPathReady) and ev.request == 1:
                    first_plan.setdefault(ev.version, now)
                elif isinstance(ev, IterationFinished):
                    finished.add(ev.version)

        unsubscribe = session.subscribe(on_event)
        peak = [rss_mb()]
        sampling = threading.Event()

        def sample() -> None:
            while not sampling.wait(0.2):
                peak[0] = max(peak[0], rss_mb())

        sampler = threading.Thread(target=sample, name="load-rss", daemon=True)
        sampler.start()
        stats = Counter(behind=0.0, last_send=0.0)
        rss_before = rss_mb()
        v0 = session.state.version
        t_start = time.perf_counter()
        try:
            for r in range(rounds):
                await _burst(
                    clients, keys, regions, session, edits, seconds, garbage, seed + r, stats
                )
                say(f"round {r + 1}/{rounds}: {stats['edits']} edits, RSS {rss_mb():.0f} MiB")
            t_last = stats["last_send"]
            deadline = time.monotonic() + 30
            while sum(handled.values()) < stats["known"] and time.monotonic() < deadline:
                await asyncio.sleep(0.005)
            drain = time.perf_counter() - t_last
            settled = await asyncio.to_thread(app.wait_drawn, settle_timeout)
            settle = time.perf_counter() - t_last
            assert settled, f"the app did not settle within {settle_timeout} s after the load"
        finally:
            unsubscribe()
            sampling.set()
            sampler.join(2)
        rss_after = rss_mb()
        with lock:
            lat = np.array(
                [first_plan[v] - applied[v] for v in applied if v in first_plan and v > v0]
            )
            versions = len([v for v in applied if v > v0])
            iterations = len([v for v in finished if v > v0])
        report = LoadReport(
            scene=session.scene.name,
            clients=n_clients,
            edits=stats["edits"],
            garbage=stats["garbage"],
            messages=stats["msgs"],
            seconds=t_last - t_start,
            handled=sum(handled.values()),
            expected=stats["known"],
            drain_s=drain,
            behind_s=stats["behind"],
            versions=versions,
            replanned=len(lat),
            latencies_s=lat,
            iterations=iterations,
            rss_before_mb=rss_before,
            rss_after_mb=rss_after,
            rss_peak_mb=max(peak[0], rss_after),
            errors=[],
            settle_s=settle,
        )
        final = await _final_check(app, regions, camera, settle_timeout) if check_final else None
        # The load's clients are still connected and still being served.
        for c in clients:
            assert c.closed_reason is None, f"a load client was dropped: {c.closed_reason}"
        return report, final
    finally:
        for c in clients:
            await c.close()


async def _final_check(app, regions, camera, settle_timeout) -> FinalCheck:
    """A new client connects, parks the boxes beside the start-goal line and moves start and
    goal back to the scene's own poses; the plan for that last edit, made from the weights
    learned until then, is compared with a fresh plan (see FinalCheck)."""
    from hyperguider.session import GlobalPathReady, PlanningFailed

    session = app.session
    late = await ViserWsClient.connect(app.url, camera=camera)
    try:
        names = sorted(k for k in late.gizmos if k.startswith("/edit/obstacles/"))
        for name, spot in zip(names, regions.aside, strict=False):
            await late.drag_to(name, spot, yaw_quaternion(0.0))
        await late.drag_to("/edit/start", regions.start, yaw_quaternion(0.0))
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not np.allclose(
            session.state.start.position, regions.start, atol=1e-6
        ):
            await asyncio.sleep(0.01)
        assert await asyncio.to_thread(app.wait_drawn, settle_timeout), "no settle after start"
        v_start = session.state.version
        # Idle now: the learned weights are what the next plan starts from.
        pos_w, act_w = session.position_weights, session.action_weights
        first: list[np.ndarray] = []
        failed: list[str] = []

        def on_event(ev) -> None:
            if isinstance(ev, GlobalPathReady) and ev.request == 1 and ev.version > v_start:
                first.append(np.asarray(ev.cells).copy())
            elif isinstance(ev, PlanningFailed) and ev.version > v_start:
                failed.append(ev.message)

        unsubscribe = session.subscribe(on_event)
        try:
            before = session.state.version
            await late.drag_to("/edit/goal", regions.goal, yaw_quaternion(0.0))
            deadline = time.monotonic() + 10
            while session.state.version == before and time.monotonic() < deadline:
                await asyncio.sleep(0.01)
            assert session.state.version > before, "the server ignored the new client's edit"
            assert await asyncio.to_thread(app.wait_drawn, settle_timeout), "no settle after goal"
        finally:
            unsubscribe()
        snap = session.snapshot()
        result = snap.result

        def shown():
            pts = late.lines.get("/path/global")
            if result is None or result.global_plan is None or pts is None:
                return False
            want = session.world.spec.index_to_world(np.asarray(result.global_plan.cells))
            return len(pts) == max(0, len(want) - 1)

        await late.wait_for(shown, 10)
        fresh_first, fresh_result, fresh_failure, fpos, fact = await asyncio.to_thread(
            fresh_plan, session, snap.state, pos_w, act_w
        )
        return FinalCheck(
            version=snap.state.version,
            state=snap.state,
            drawn_version=app.path_layer.drawn_version,
            session_result=result,
            first_global=first[0] if first else None,
            fresh_first_global=fresh_first,
            fresh_result=fresh_result,
            fresh_failure=fresh_failure,
            session_failure=failed[-1] if failed else None,
            client_global=late.lines.get("/path/global"),
            weights_equal=(session.position_weights == fpos and session.action_weights == fact),
            weights=(pos_w, act_w, session.position_weights, session.action_weights, fpos, fact),
        )
    finally:
        await late.close()
