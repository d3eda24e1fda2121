"""One log line per misbehaving websocket client.

A client that sends bytes viser cannot decode (a raw websocket tool, a fuzzer, a mismatched
client) makes viser's connection handler raise; the `websockets` library then logs
"connection handler failed" with a full traceback and drops that client. Dropping it is right,
and the server keeps serving everyone else, but a traceback per bad client floods the log. The
handler is a closure inside viser's server, so instead of wrapping it this filter rewrites that
one log record into one line naming the client's address and the error. `quiet_rich` hushes
viser's start banner (it names the inner port, which refuses browsers)."""

from __future__ import annotations

import contextlib
import logging

import rich

_LOGGER = "websockets.server"
_MESSAGE = "connection handler failed"


class OneLinePerBadClient(logging.Filter):
    """Turns websockets' "connection handler failed" traceback into one warning line."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.getMessage() != _MESSAGE or not record.exc_info:
            return True
        exc = record.exc_info[1]
        peer = getattr(record, "websocket", None)
        address = getattr(peer, "remote_address", None)
        who = f"{address[0]}:{address[1]}" if address else "a client"
        record.msg = "dropped websocket client %s: it sent a message viser cannot read (%s: %s)"
        record.args = (who, type(exc).__name__, str(exc)[:200] or "no detail")
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        record.exc_info = None
        record.exc_text = None
        return True


def install() -> None:
    """Add the filter to the websockets server logger (once per process)."""
    logger = logging.getLogger(_LOGGER)
    if not any(isinstance(f, OneLinePerBadClient) for f in logger.filters):
        logger.addFilter(OneLinePerBadClient())


@contextlib.contextmanager
def quiet_rich():
    """Silence rich's console (only viser prints through it) for a moment."""
    console = rich.get_console()
    before, console.quiet = console.quiet, True
    try:
        yield
    finally:
        console.quiet = before


__all__ = ["OneLinePerBadClient", "install", "quiet_rich"]
