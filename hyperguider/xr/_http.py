"""The XR bridge's HTTP side: what the one port answers besides the websocket upgrade.

Every request passes the Origin policy first; the websocket at WS_PATH also needs the access
token (when there is one); the rest is the client bundle under PATH, read-only, with a strict
Content-Security-Policy. Kept apart from the bridge so the gate can be read in one place.
"""

from __future__ import annotations

import logging
import mimetypes
from importlib import resources
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import ServerConnection
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from ..access import OriginPolicy, token_matches

log = logging.getLogger(__name__)

PATH = "/xr/"
WS_PATH = "/xr/ws"


def static_dir() -> Path:
    """The built client bundle shipped in the package (hyperguider/xr/static)."""
    return Path(str(resources.files("hyperguider.xr") / "static"))


def bundle_files() -> dict[str, Path]:
    """The bundle's files by name: the only paths under PATH the bridge serves."""
    return {p.name: p for p in static_dir().glob("*") if p.is_file()}


def answer_request(
    connection: ServerConnection,
    request: Request,
    policy: OriginPolicy,
    token: str | None,
    files: dict[str, Path],
) -> Response | None:
    """The answer to one HTTP request, or None to let a websocket upgrade through."""
    url = urlsplit(request.path)
    why = policy.refusal(request.headers)
    if why is not None:
        log.warning("XR: refused a request (%s)", why)
        return connection.respond(403, f"{why}\n")
    if url.path == WS_PATH:
        if token is not None:
            given = parse_qs(url.query).get("token", [""])[0]
            if not token_matches(given, token):
                log.warning("XR: refused a websocket with a wrong or missing token")
                return connection.respond(403, "access token missing or wrong\n")
        return None
    if url.path == "/favicon.ico":
        return Response(204, "No Content", Headers(), b"")
    if url.path in ("/xr", "/"):
        return Response(
            302,
            "Found",
            Headers([("Location", PATH + (f"?{url.query}" if url.query else ""))]),
            b"",
        )
    name = url.path[len(PATH) :] if url.path.startswith(PATH) else None
    if name == "":
        name = "index.html"
    path = files.get(name) if name else None
    if path is None:
        return connection.respond(404, "not found\n")
    ctype = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
    if ctype.startswith("text/") or ctype.endswith("javascript"):
        ctype += "; charset=utf-8"
    headers = Headers(
        [
            ("Content-Type", ctype),
            ("Cache-Control", "no-cache"),
            ("X-Content-Type-Options", "nosniff"),
            ("Content-Security-Policy", "default-src 'self'; connect-src 'self' ws: wss:"),
        ]
    )
    return Response(200, "OK", headers, path.read_bytes())
