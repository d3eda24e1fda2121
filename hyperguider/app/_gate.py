"""The token gate in front of the viser app when it is reachable from other machines.

viser has no authentication, and its HTTP and websocket handshake are a closure inside
`ViserServer` (nothing to wrap without patching its internals). So when `serve` binds a
non-loopback address, viser itself listens on 127.0.0.1 only, and this small proxy (the
`websockets` package viser already uses) listens on the public address instead:

- every HTTP request and websocket handshake must carry the access token, either as
  `?token=...` (the URL `serve` prints) or as the `hyperguider_token` cookie the first valid
  request sets (viser's page opens its websocket without the query string, so the browser
  brings the cookie; HttpOnly, SameSite=Strict, so another site's page cannot use it);
- a websocket handshake whose Origin is not this server's own host:port is refused (a web
  page from another site cannot drive the session, token or not);
- refusals are logged as one line, at most one per client address every 10 s;
- then HTTP requests are fetched from viser and websocket frames are relayed both ways,
  unchanged (viser's subprotocol included).
"""

from __future__ import annotations

import asyncio
import hmac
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

from ..errors import HyperGuiderError
from ..loop_thread import LoopThread

log = logging.getLogger(__name__)

COOKIE = "hyperguider_token"
_QUIET_S = 10.0
"""Least seconds between two refusal lines for one client address."""
_MAX_MESSAGE = 50 * 1024 * 1024
"""Same limit as viser's own websocket (a render read-back is large)."""


class GateError(HyperGuiderError):
    """The gate cannot start (port taken)."""


class TokenGate:
    """Listens on `host:port`, checks the token and Origin, relays to viser on
    127.0.0.1:`backend_port`. `close()` stops it."""

    def __init__(
        self,
        host: str,
        port: int,
        backend_port: int,
        token: str,
        *,
        tls: ssl.SSLContext | None = None,
    ) -> None:
        if len(token) < 8 or not token.isascii() or not token.isprintable():
            raise GateError("the access token must be at least 8 printable ASCII characters")
        self.host, self.token = host, token
        self.tls = tls
        """Server TLS context: HTTPS and WSS on the public port (the token, its cookie and
        every frame then travel encrypted); None for plain HTTP."""
        self.port = int(port)
        self.backend = f"127.0.0.1:{int(backend_port)}"
        self.refused = 0
        """Requests and handshakes refused so far (tests read it)."""
        self._last_line: dict[str, float] = {}
        self._thread = LoopThread("hyperguider-gate", self._main)
        error = self._thread.start()
        if error is not None:
            raise GateError(f"cannot listen on {host}:{port}: {error}")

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
            self._thread.ready()
            await stop.wait()

    # ------------------------------------------------------------------ checks
    def _token_ok(self, request: Request) -> tuple[bool, bool]:
        """(token accepted, it came in the query string)."""
        query = parse_qs(urlsplit(request.path).query).get("token", [""])[0]
        if query and hmac.compare_digest(query.encode(), self.token.encode()):
            return True, True
        cookie = SimpleCookie()
        try:
            cookie.load(request.headers.get("Cookie", ""))
        except Exception:  # a malformed Cookie header is a missing token
            return False, False
        given = cookie[COOKIE].value if COOKIE in cookie else ""
        return bool(given) and hmac.compare_digest(given.encode(), self.token.encode()), False

    def _refuse(self, connection: ServerConnection, status: int, why: str) -> Response:
        self.refused += 1
        peer = connection.remote_address[0] if connection.remote_address else "?"
        now = time.monotonic()
        if now - self._last_line.get(peer, -_QUIET_S) >= _QUIET_S:
            self._last_line[peer] = now
            log.warning("refused a request from %s: %s", peer, why)
        return connection.respond(status, f"{why}\n")

    async def _check(self, connection: ServerConnection, request: Request) -> Response | None:
        ok, in_query = self._token_ok(request)
        if not ok:
            return self._refuse(connection, 403, "access token missing or wrong")
        if request.headers.get("Upgrade", "").lower() == "websocket":
            origin = request.headers.get("Origin")
            host = request.headers.get("Host", "")
            if origin is not None and urlsplit(origin).netloc.lower() != host.lower():
                return self._refuse(connection, 403, "origin not allowed")
            return None
        response = await asyncio.to_thread(self._fetch, request.path)
        if in_query:
            secure = "; Secure" if self.tls is not None else ""  # never sent over plain HTTP
            response.headers["Set-Cookie"] = (
                f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict{secure}"
            )
        return response

    def _fetch(self, path: str) -> Response:
        """One HTTP GET from viser (static files only: its page and assets)."""
        url = f"http://{self.backend}{urlsplit(path).path or '/'}"
        try:
            with urllib.request.urlopen(url, timeout=30) as r:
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


__all__ = ["COOKIE", "GateError", "TokenGate"]
