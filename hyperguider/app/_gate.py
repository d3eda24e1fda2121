"""The gate in front of viser: every browser and client reaches the app through it.

viser has no authentication and no Origin check, and its HTTP and websocket handshake are a
closure inside `ViserServer` (nothing to wrap without patching its internals). So viser listens
on 127.0.0.1 at a port of its own choosing, and this small proxy (the `websockets` package
viser already uses) listens on the address the operator asked for, loopback included:

- a request whose Origin is not this port's own scheme://host:port (or one the operator
  allowed) is refused, websocket handshake or page, token or not; on a loopback bind so is a
  Host header that does not name the loopback (DNS rebinding; `access.OriginPolicy`);
- unless the operator opted out (`--no-token`, loopback only) every HTTP request and websocket
  handshake must carry the access token, either as `?token=...` (the URL `serve` prints) or as
  the cookie the first valid request sets (viser's page opens its websocket without the query
  string, so the browser brings the cookie; HttpOnly, SameSite=Strict, Secure over TLS, and
  named after the port so that two servers on one machine keep their own);
- refusals are logged as one line, at most one per client address every 10 s;
- then HTTP requests are fetched from viser and websocket frames are relayed both ways,
  unchanged (viser's subprotocol included), with a per-start secret header that viser's side
  checks (`admit_gate_only`): a local process that finds viser's inner port and skips the gate
  gets its websocket closed before anything is sent. (The inner port's plain HTTP serves only
  viser's own static client files, the same for every install.)
"""

from __future__ import annotations

import asyncio
import logging
import ssl
import time
import urllib.error
import urllib.request
from http.cookies import SimpleCookie
from urllib.parse import parse_qs, urlsplit

import websockets
from websockets.asyncio.client import connect
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from ..access import OriginPolicy, check_token, is_loopback, shown_host, token_matches
from ..errors import HyperGuiderError
from ..loop_thread import LoopThread

log = logging.getLogger(__name__)

COOKIE = "hyperguider_token"
"""The token cookie's name; the gate's own is `COOKIE_<port>` (`TokenGate.cookie`)."""
GATE_HEADER = "X-HyperGuider-Gate"
"""The header carrying the per-start secret from the gate to viser (`admit_gate_only`)."""
_QUIET_S = 10.0
"""Least seconds between two refusal lines for one client address."""
_MAX_MESSAGE = 50 * 1024 * 1024
"""Same limit as viser's own websocket (a render read-back is large)."""


class GateError(HyperGuiderError):
    """The gate cannot start (port taken, a bad token, no token off loopback)."""


class TokenGate:
    """Listens on `host:port`, checks Origin, Host and the token (`token=None`: no token,
    loopback only), relays to viser on 127.0.0.1:`backend_port` with `secret` in
    `GATE_HEADER`. `origins`: extra allowed Origins. `close()` stops it."""

    def __init__(
        self,
        host: str,
        port: int,
        backend_port: int,
        token: str | None,
        *,
        secret: str,
        tls: ssl.SSLContext | None = None,
        origins: tuple[str, ...] = (),
    ) -> None:
        if token is None and not is_loopback(host):
            raise GateError(f"an access token is required off loopback (host {host})")
        try:
            self.token = None if token is None else check_token(token)
        except HyperGuiderError as exc:
            raise GateError(str(exc)) from None
        self.host, self.tls, self._secret = host, tls, secret
        """tls: server TLS context: HTTPS and WSS on the public port (the token, its cookie
        and every frame then travel encrypted); None for plain HTTP."""
        self.port = int(port)
        self.backend = f"127.0.0.1:{int(backend_port)}"
        self.refused = 0
        """Requests and handshakes refused so far (tests read it)."""
        self._origins = tuple(origins)
        self._policy: OriginPolicy | None = None
        self._last_line: dict[str, float] = {}
        self._thread = LoopThread("hyperguider-gate", self._main)
        error = self._thread.start()
        if error is not None:
            if isinstance(error, HyperGuiderError):
                raise GateError(str(error)) from None
            raise GateError(f"cannot listen on {host}:{port}: {error}")

    @property
    def cookie(self) -> str:
        """This gate's cookie name (per port: cookies are per host, not per port)."""
        return f"{COOKIE}_{self.port}"

    @property
    def url(self) -> str:
        """The page's URL, with the token when there is one (one click opens the app)."""
        scheme = "https" if self.tls is not None else "http"
        query = f"?token={self.token}" if self.token else ""
        return f"{scheme}://{shown_host(self.host)}:{self.port}/{query}"

    def close(self) -> None:
        self._thread.close()

    # ------------------------------------------------------------------ loop
    async def _main(self, stop: asyncio.Event) -> None:
        async with serve(
            self._relay,
            self.host,
            self.port,
            process_request=self._check,
            select_subprotocol=lambda _conn, offered: next(
                (p for p in offered if p.startswith("viser-v")), None
            ),
            max_size=_MAX_MESSAGE,
            compression=None,
            server_header="HyperGuider",
            ssl=self.tls,
        ) as server:
            self.port = int(list(server.sockets)[0].getsockname()[1])
            scheme = "https" if self.tls is not None else "http"
            self._policy = OriginPolicy(scheme, self.host, self.port, self._origins)
            self._thread.ready()
            await stop.wait()

    # ------------------------------------------------------------------ checks
    def _token_ok(self, request: Request) -> tuple[bool, bool]:
        """(token accepted, it came in the query string)."""
        if self.token is None:
            return True, False
        query = parse_qs(urlsplit(request.path).query).get("token", [""])[0]
        if token_matches(query, self.token):
            return True, True
        cookie = SimpleCookie()
        try:
            cookie.load(request.headers.get("Cookie", ""))
        except Exception:  # a malformed Cookie header is a missing token
            return False, False
        given = cookie[self.cookie].value if self.cookie in cookie else ""
        return token_matches(given, self.token), False

    def _refuse(self, connection: ServerConnection, status: int, why: str) -> Response:
        self.refused += 1
        peer = connection.remote_address[0] if connection.remote_address else "?"
        now = time.monotonic()
        if now - self._last_line.get(peer, -_QUIET_S) >= _QUIET_S:
            self._last_line[peer] = now
            log.warning("refused a request from %s: %s", peer, why)
        return connection.respond(status, f"{why}\n")

    async def _check(self, connection: ServerConnection, request: Request) -> Response | None:
        policy = self._policy
        assert policy is not None  # set before the gate reports ready
        why = policy.refusal(request.headers)
        if why is not None:
            return self._refuse(connection, 403, why)
        ok, in_query = self._token_ok(request)
        if not ok:
            return self._refuse(connection, 403, "access token missing or wrong")
        if request.headers.get("Upgrade", "").lower() == "websocket":
            return None
        response = await asyncio.to_thread(self._fetch, request.path)
        if in_query:
            secure = "; Secure" if self.tls is not None else ""  # never sent over plain HTTP
            response.headers["Set-Cookie"] = (
                f"{self.cookie}={self.token}; Path=/; HttpOnly; SameSite=Strict{secure}"
            )
        return response

    def _fetch(self, path: str) -> Response:
        """One HTTP GET from viser (static files only: its page and assets)."""
        url = f"http://{self.backend}{urlsplit(path).path or '/'}"
        request = urllib.request.Request(url, headers={GATE_HEADER: self._secret})
        try:
            with urllib.request.urlopen(request, timeout=30) as r:
                body, status, reason, headers = r.read(), r.status, r.reason, r.headers
        except urllib.error.HTTPError as exc:
            body, status, reason, headers = exc.read(), exc.code, exc.reason, exc.headers
        except OSError as exc:
            why = f"viser is not answering: {exc}\n".encode()
            return Response(502, "Bad Gateway", Headers(), why)
        keep = [
            (k, v)
            for k, v in headers.items()
            if k.lower() in ("content-type", "cache-control", "etag", "last-modified")
        ]
        return Response(status, str(reason), Headers(keep), body)

    # ------------------------------------------------------------------ relay
    async def _relay(self, client: ServerConnection) -> None:
        protocols = [client.subprotocol] if client.subprotocol else None
        try:
            async with connect(
                f"ws://{self.backend}/",
                subprotocols=protocols,
                additional_headers={GATE_HEADER: self._secret},
                max_size=None,
                compression=None,
                open_timeout=20,
            ) as upstream:

                async def pump(src, dst) -> None:
                    async for message in src:
                        await dst.send(message)

                tasks = [
                    asyncio.create_task(pump(client, upstream)),
                    asyncio.create_task(pump(upstream, client)),
                ]
                await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
                for t in tasks:
                    t.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)
        except (OSError, websockets.exceptions.WebSocketException) as exc:
            log.debug("relay ended: %s", exc)
        finally:
            await client.close()


def admit_gate_only(server, secret: str) -> None:
    """Make viser's websocket (`server`: a `viser.ViserServer`) close every connection whose
    handshake lacks `secret` in `GATE_HEADER`, before anything is sent to it.

    viser offers no handshake hook, so this rides on its server's connect callbacks, which run
    before the connection's senders start (viser 1.1.x, bounded in pyproject.toml). Clients
    that slipped in between viser's start and this call are disconnected."""
    infra = server._websock_server
    last = [-_QUIET_S]

    async def check(conn) -> None:
        ws = infra._live_connections.get(conn.client_id)
        if ws is None:
            return
        request = ws.request
        given = request.headers.get(GATE_HEADER, "") if request is not None else ""
        if token_matches(given, secret):
            return
        now = time.monotonic()
        if now - last[0] >= _QUIET_S:
            last[0] = now
            log.warning("refused a websocket to viser's inner port that skipped the gate")
        await ws.close(1008, "connect through the HyperGuider gate")

    infra.on_client_connect(check)
    infra.disconnect_all_clients()


__all__ = ["COOKIE", "GATE_HEADER", "GateError", "TokenGate", "admit_gate_only"]
