"""Who may talk to a front end's port: the access token and the same-origin rule, shared by
the desktop app's gate (app/_gate.py) and the XR bridge (xr/server.py).

A browser sends `Origin` on every websocket handshake and on cross-site requests, and a page
of another site can open a websocket to 127.0.0.1 as easily as to its own host. So each port
answers only Origins it names itself: its own scheme://host:port (with the loopback aliases
and, bound to every interface, the machine's own names) plus what the operator passes. On a
loopback bind the `Host` header must name the loopback too, so that a hostile name re-bound to
127.0.0.1 (DNS rebinding) does not pass for this server. Jupyter does the same.
"""

from __future__ import annotations

import hmac
import ipaddress
import re
import secrets
import socket
from collections.abc import Iterable
from urllib.parse import urlsplit

from .errors import HyperGuiderError

WILDCARD_HOSTS = ("0.0.0.0", "", "::")
"""Bind addresses that mean every interface."""
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
_DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


class AccessError(HyperGuiderError):
    """A bad token or origin setting (one line, before anything listens)."""


def is_loopback(host: str) -> bool:
    """True for localhost and the loopback addresses (only this machine can connect)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def lan_address() -> str:
    """The address other machines on the LAN reach this one by (no packet is sent)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))
            return s.getsockname()[0]
        except OSError:
            return "127.0.0.1"


def shown_host(host: str) -> str:
    """The host to print in a URL for a server bound to `host` (a wildcard bind prints the LAN
    address a headset or laptop reaches; IPv6 goes in brackets)."""
    shown = lan_address() if host in WILDCARD_HOSTS else host
    return f"[{shown}]" if ":" in shown else shown


def new_token() -> str:
    """A fresh access token: 16 random bytes, URL-safe base64."""
    return secrets.token_urlsafe(16)


_TOKEN = re.compile(r"[A-Za-z0-9._~-]{8,}")


def check_token(token: str) -> str:
    """`token` when it can be an access token: it travels unescaped in URLs and cookies, so
    only the characters a URL needs no escape for."""
    if not _TOKEN.fullmatch(token):
        raise AccessError(
            "the access token must be at least 8 characters, each a letter, digit or - . _ ~"
        )
    return token


def token_matches(given: str, token: str) -> bool:
    """Constant-time comparison (the time taken does not tell how much of a guess was right)."""
    return bool(given) and hmac.compare_digest(given.encode(), token.encode())


def _origin_key(url: str) -> tuple[str, str, int] | None:
    try:
        parts = urlsplit(url.strip().rstrip("/"))
        port = parts.port
    except ValueError:
        return None
    scheme = parts.scheme.lower()
    if not parts.hostname or scheme not in _DEFAULT_PORTS:
        return None
    return scheme, parts.hostname.lower(), port or _DEFAULT_PORTS[scheme]


class OriginPolicy:
    """The Origins and Host names one port answers. `origins`: extra allowed Origins the
    operator named (scheme://host[:port]); a malformed one is an AccessError."""

    def __init__(self, scheme: str, host: str, port: int, origins: Iterable[str] = ()) -> None:
        if host in WILDCARD_HOSTS:
            names = {*LOOPBACK_NAMES, lan_address(), socket.gethostname()}
        elif is_loopback(host):
            names = {*LOOPBACK_NAMES, host}
        else:
            names = {host}
        self.loopback_only = is_loopback(host)
        """Bound to the loopback: a Host header must name the loopback as well."""
        self.names = frozenset(n.lower().strip("[]") for n in names if n)
        self.allowed = {(scheme, name, int(port)) for name in self.names}
        for o in origins:
            key = _origin_key(o)
            if key is None:
                raise AccessError(f"--allow-origin {o!r} is not scheme://host[:port]")
            self.allowed.add(key)

    def refusal(self, headers) -> str | None:
        """Why a request with these `headers` (websockets' `Headers`) is refused, or None.
        A repeated Host or Origin header is refused (which one would the browser mean?)."""
        hosts, origins = headers.get_all("Host"), headers.get_all("Origin")
        if len(hosts) > 1 or len(origins) > 1:
            return "repeated Host or Origin header"
        if not self.host_ok(hosts[0] if hosts else None):
            return "host not allowed"
        if not self.origin_ok(origins[0] if origins else None):
            return "origin not allowed"
        return None

    def origin_ok(self, origin: str | None) -> bool:
        """No Origin (a client that is not a browser, or a same-origin page load) passes; a
        browser's Origin must be one this port answers ("null" never is)."""
        if origin is None:
            return True
        return _origin_key(origin) in self.allowed

    def host_ok(self, host_header: str | None) -> bool:
        """On a loopback bind the Host must be a loopback name (DNS rebinding); elsewhere any."""
        if not self.loopback_only:
            return True
        if not host_header:
            return False
        try:
            name = urlsplit(f"//{host_header}").hostname or ""
        except ValueError:
            return False
        return name.lower() in self.names


__all__ = [
    "AccessError",
    "OriginPolicy",
    "check_token",
    "is_loopback",
    "lan_address",
    "new_token",
    "shown_host",
    "token_matches",
]
