"""The XR bridge: one websocket + static-file server in the `serve` process, on its own thread.

It serves the WebXR client's bundle under /xr/ and a websocket at /xr/ws. It subscribes to the
Session's events and forwards session state to every headset, and turns validated client
messages into Session edit calls. It holds no planning logic.

Threads: session events arrive on the planner (or editing) thread and are handed to the
bridge's asyncio loop with `call_soon_threadsafe`; the loop coalesces them and reads one
`snapshot()` per send, so a frame never mixes two edit states. Edits run in a worker thread, in
order per client. Heavy frames (scene, result poses) are built off the loop.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from pathlib import Path

from websockets.asyncio.server import ServerConnection, broadcast, serve
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request

from ..access import OriginPolicy, check_token, is_loopback, new_token, shown_host
from ..errors import HyperGuiderError
from ..loop_thread import LoopThread
from ..session import (
    EditApplied,
    GlobalPathReady,
    IterationFinished,
    LearningFinished,
    LocalProgress,
    PlanningFailed,
    PreviewReady,
    StandableChanged,
    StatusChanged,
)
from . import messages, payloads, protocol
from ._http import PATH, answer_request, bundle_files
from .cert import server_tls

log = logging.getLogger(__name__)

SESSION_POLL_S = 0.25
"""How often the bridge looks whether the app swapped its Session (another scene or robot)."""


class XRError(HyperGuiderError):
    """The XR bridge cannot start (port taken, unreadable TLS files, bad token)."""


class XRBridge:
    """Serves the WebXR client and bridges it to a Session. `close()` stops it (also `with`).

    session_source: returns the Session on show (the viser app swaps sessions on a scene
    change); the bridge follows it. token: required in the websocket URL when set (always set
    with a non-loopback host unless `token` is given). tls: (cert file, key file) for HTTPS/WSS.
    allowed_origins: Origins accepted besides the bridge's own scheme://host:port
    (`access.OriginPolicy`).
    """

    def __init__(
        self,
        session_source: Callable[[], object],
        *,
        host: str = "127.0.0.1",
        port: int = 8081,
        token: str | None = None,
        tls: tuple[str | Path, str | Path] | None = None,
        allowed_origins: tuple[str, ...] = (),
    ) -> None:
        self._source = session_source
        self.host = host
        if token is None and not is_loopback(host):
            token = new_token()
        try:
            self.token = None if token is None else check_token(token)
        except HyperGuiderError as exc:
            raise XRError(str(exc)) from None
        self.allowed_origins = tuple(allowed_origins)
        self._policy: OriginPolicy | None = None
        self._ssl = None
        if tls is not None:
            try:
                self._ssl = server_tls(*tls)
            except HyperGuiderError as exc:
                raise XRError(str(exc)) from exc
        self._files = bundle_files()
        self.clients: set[ServerConnection] = set()
        self.errors = 0
        """Client messages answered with `error` (tests and the soak read it)."""
        self._session = None
        self._unsubscribe = None
        self._epoch = 0
        self._dirty: set[str] = set()
        self._preview = None
        self._progress = None
        self._scene_cache: tuple[object, bytes] | None = None
        self._sent_result = None
        self._port_arg = int(port)
        self.port = self._port_arg
        self._thread = LoopThread("hyperguider-xr", self._main)
        error = self._thread.start()
        if isinstance(error, HyperGuiderError):
            raise XRError(str(error)) from None
        if error is not None:
            raise XRError(f"XR bridge cannot listen on {host}:{port}: {error}")

    # ================================================================== basics
    @property
    def url(self) -> str:
        """The page's URL (with the access token when there is one)."""
        scheme = "https" if self._ssl else "http"
        # Bound to every interface: print the address a headset on the LAN reaches.
        query = f"?token={self.token}" if self.token else ""
        return f"{scheme}://{shown_host(self.host)}:{self.port}{PATH}{query}"

    def close(self) -> None:
        self._thread.close()
        if self._unsubscribe:
            self._unsubscribe()

    def __enter__(self) -> XRBridge:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ================================================================== loop
    async def _main(self, stop: asyncio.Event) -> None:
        self._wake = asyncio.Event()
        async with serve(
            self._handle,
            self.host,
            self._port_arg,
            process_request=self._process_request,
            ssl=self._ssl,
            max_size=2**20,  # bigger than MAX_MESSAGE_BYTES: refused with an error answer
            compression=None,
            server_header="HyperGuider",
        ) as server:
            self.port = int(list(server.sockets)[0].getsockname()[1])
            scheme = "https" if self._ssl else "http"
            self._policy = OriginPolicy(scheme, self.host, self.port, self.allowed_origins)
            self._follow_session()
            self._thread.ready()
            pump = asyncio.create_task(self._pump())
            await stop.wait()
            pump.cancel()
            for ws in list(self.clients):
                await ws.close(1001, "server shutting down")

    # ================================================================== HTTP, origin, token
    def _process_request(self, connection: ServerConnection, request: Request):
        policy = self._policy
        assert policy is not None  # set before the bridge reports ready
        return answer_request(connection, request, policy, self.token, self._files)

    # ================================================================== session following
    def _follow_session(self) -> bool:
        """Subscribe to the session on show; True when it changed."""
        session = self._source()
        if session is self._session:
            return False
        if self._unsubscribe:
            self._unsubscribe()
        self._session = session
        self._epoch += 1
        self._preview = None
        self._progress = None
        self._sent_result = None
        loop = self._thread.loop

        def on_event(ev, s=session) -> None:
            try:
                loop.call_soon_threadsafe(self._note, s, ev)
            except RuntimeError:  # loop closed during shutdown
                pass

        self._unsubscribe = session.subscribe(on_event)
        self._dirty = {"scene", "standable", "state", "status", "weights", "result"}
        self._scene_cache = None
        asyncio.get_running_loop().create_task(self._scene_frame(session))  # warm the cache
        return True

    def _note(self, session, ev) -> None:
        """Loop thread: remember what changed; the pump sends it."""
        if session is not self._session:
            return
        if isinstance(ev, EditApplied):
            self._dirty |= {"state", "status"}
            if ev.edit.changes_weights:
                self._dirty.add("weights")
        elif isinstance(ev, GlobalPathReady):
            self._preview = (ev.version, ev.points, ev.request)
            self._dirty.add("preview")
        elif isinstance(ev, PreviewReady):  # a drag in progress, here or on the desktop
            self._preview = (ev.version, ev.points if ev.ok else ev.points[:0], 0)
            self._dirty.add("preview")
        elif isinstance(ev, StandableChanged):  # the planner synced boxes into its maps
            self._dirty.add("standable")
        elif isinstance(ev, LocalProgress):
            self._progress = (ev.version, ev.states, ev.requests)
            self._dirty.add("status")
        elif isinstance(ev, IterationFinished):
            self._dirty |= {"result", "weights", "status"}
        elif isinstance(ev, StatusChanged | LearningFinished | PlanningFailed):
            self._dirty.add("status")
            if isinstance(ev, PlanningFailed):
                notice = messages.Notice(version=ev.version, message=ev.message)
                self._broadcast(messages.encode(notice))
        self._wake.set()

    def _broadcast(self, message) -> None:
        if self.clients:
            broadcast(self.clients, message)

    async def _pump(self) -> None:
        while True:
            try:
                await asyncio.wait_for(self._wake.wait(), SESSION_POLL_S)
            except TimeoutError:
                pass
            self._wake.clear()
            try:
                self._follow_session()
                await self._send_dirty()
            except Exception:
                log.exception("XR: sending an update failed")

    async def _send_dirty(self) -> None:
        if not self.clients:
            return  # kept for later; a new client gets a full sync anyway
        dirty, self._dirty = self._dirty, set()
        if not dirty:
            return
        session = self._session
        snap = session.snapshot()
        if "scene" in dirty:
            self._broadcast(await self._scene_frame(session))
            dirty |= {"standable", "state", "status", "weights", "result"}
        if "standable" in dirty:
            self._broadcast(await asyncio.to_thread(payloads.standable_frame, session, snap))
        if "state" in dirty:
            self._broadcast(payloads.state_message(snap.state))
        if "preview" in dirty and self._preview is not None:
            version, points, request = self._preview
            if version == snap.state.version:
                self._broadcast(payloads.preview_frame(version, points, request))
        if "status" in dirty:
            self._broadcast(payloads.status_message(snap, self._progress))
        if "weights" in dirty:
            self._broadcast(await asyncio.to_thread(payloads.weights_frame, session, snap))
        result = snap.result
        if "result" in dirty and result is not None and result is not self._sent_result:
            self._sent_result = result
            asyncio.create_task(self._send_result(session, result))

    async def _send_result(self, session, result) -> None:
        frame = await asyncio.to_thread(payloads.result_frame, session, result)
        if session is self._session and result.version == session.state.version:
            self._broadcast(frame)

    async def _scene_frame(self, session) -> bytes:
        cached = self._scene_cache
        if cached is None or cached[0] is not session:
            frame = await asyncio.to_thread(payloads.scene_frame, session)
            cached = self._scene_cache = (session, frame)
        return cached[1]

    async def _initial(self, ws: ServerConnection):
        """Everything a new client needs, from one snapshot; returns the session it showed."""
        session = self._session
        snap = session.snapshot()
        await ws.send(
            messages.encode(
                messages.Hello(
                    protocol=protocol.PROTOCOL, epoch=self._epoch, version=snap.state.version
                )
            )
        )
        await ws.send(await self._scene_frame(session))
        await ws.send(await asyncio.to_thread(payloads.standable_frame, session, snap))
        await ws.send(payloads.state_message(snap.state))
        await ws.send(payloads.status_message(snap, self._progress))
        await ws.send(await asyncio.to_thread(payloads.weights_frame, session, snap))
        if snap.result is not None and snap.result.version == snap.state.version:
            await ws.send(await asyncio.to_thread(payloads.result_frame, session, snap.result))
        return session

    # ================================================================== clients
    async def _handle(self, ws: ServerConnection) -> None:
        peer = ws.remote_address
        log.info("XR client connected from %s", peer)
        try:
            shown = await self._initial(ws)
            self.clients.add(ws)
            if shown is self._session:
                self._dirty.discard("scene")
            # What changed while the initial frames were built goes out again (versions let
            # the client drop what it already has).
            self._dirty |= {"standable", "state", "status", "result"}
            self._sent_result = None
            self._wake.set()
            async for raw in ws:
                await self._on_message(ws, raw)
        except ConnectionClosed:
            pass
        except Exception:
            log.exception("XR: client %s handler failed", peer)
        finally:
            self.clients.discard(ws)
            log.info("XR client %s left", peer)

    async def _on_message(self, ws: ServerConnection, raw) -> None:
        ref = None
        try:
            if isinstance(raw, bytes):
                raise protocol.ProtocolError("client messages are JSON text frames, not binary")
            msg = protocol.decode(raw)
            ref = msg.id
            kind = protocol.message_type(msg)
            if isinstance(msg, protocol.Ping):
                pong = messages.Pong(ref=ref, t=msg.t, server_ms=time.time() * 1e3)
                await ws.send(messages.encode(pong))
                return
            session = self._session
            value = await asyncio.to_thread(_apply, session, msg)
            await ws.send(
                messages.encode(
                    messages.Ack(ref=ref, what=kind, result=value, version=session.state.version)
                )
            )
        except (protocol.ProtocolError, HyperGuiderError) as exc:
            self.errors += 1
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            log.warning("XR client %s: %s", ws.remote_address, text[:300])
            await ws.send(messages.encode(messages.ErrorReply(ref=ref, message=text[:500])))
        except ConnectionClosed:
            raise
        except Exception as exc:
            self.errors += 1
            log.exception("XR: message from %s failed", ws.remote_address)
            reply = messages.ErrorReply(ref=ref, message=f"internal error {type(exc).__name__}")
            await ws.send(messages.encode(reply))


def _apply(session, msg):
    """Turn one validated message into its Session call; returns a JSON-able result."""
    P = protocol
    if isinstance(msg, P.SetStart):
        session.set_start(msg.position, msg.yaw)
    elif isinstance(msg, P.SetGoal):
        session.set_goal(msg.position, msg.yaw)
    elif isinstance(msg, P.AddObstacle):
        return session.add_obstacle(msg.center, msg.size, msg.yaw)
    elif isinstance(msg, P.MoveObstacle):
        session.move_obstacle(msg.obstacle, msg.center, msg.yaw, preview=msg.preview)
    elif isinstance(msg, P.ResizeObstacle):
        session.resize_obstacle(msg.obstacle, msg.size)
    elif isinstance(msg, P.RemoveObstacle):
        session.remove_obstacle(msg.obstacle)
    elif isinstance(msg, P.AddWaypoint):
        return session.add_waypoint(msg.position, msg.index)
    elif isinstance(msg, P.MoveWaypoint):
        session.move_waypoint(msg.waypoint, msg.position, preview=msg.preview)
    elif isinstance(msg, P.RemoveWaypoint):
        session.remove_waypoint(msg.waypoint)
    elif isinstance(msg, P.Learn):
        session.learn(msg.max_iterations, wait=False)
    elif isinstance(msg, P.Iterate):
        session.learn(1, wait=False)
    elif isinstance(msg, P.Plan):
        session.plan()
    elif isinstance(msg, P.Undo):
        return session.undo()
    elif isinstance(msg, P.Redo):
        return session.redo()
    return None
