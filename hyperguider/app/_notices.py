"""The operator's notices and the last refused edit: queued from any thread, sent by the draw
thread; `guard` wraps a GUI callback so its errors become a notice and nothing escapes."""

from __future__ import annotations

import functools
import logging
import threading
from collections.abc import Callable
from typing import Any, cast

import viser

from ..errors import HyperGuiderError
from ._redraw import Redraw

log = logging.getLogger(__name__)

Notice = tuple[str, str, str, "viser.ClientHandle | None"]
"""(title, body, colour, client or None for everyone)."""


class Notices:
    """Queued notifications and the status line's last error, on the server they go to."""

    def __init__(
        self,
        server: viser.ViserServer,
        redraw: Callable[[Redraw], None],
        switching: Callable[[], bool],
    ) -> None:
        self._server = server
        self._redraw = redraw
        self._switching = switching
        self._lock = threading.Lock()
        self._queue: list[Notice] = []
        self._edit_error = ""

    def guard(self, what: str, fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
        """Wrap a GUI callback: a HyperGuiderError becomes a notification (to the client that
        clicked) and the status line; anything else is logged; nothing escapes to viser."""

        @functools.wraps(fn)
        def run(event):
            try:
                return fn(event)
            except HyperGuiderError as exc:
                self.report_error(
                    f"{what}: {exc}", notify=True, client=getattr(event, "client", None)
                )
            except Exception as exc:
                log.exception("GUI callback %s failed", what)
                self.report_error(
                    f"{what}: internal error {type(exc).__name__}: {exc}", notify=True
                )

        return run

    def report_error(self, message: str, *, notify: bool = True, client=None) -> None:
        with self._lock:
            self._edit_error = message
            if notify:
                self._queue.append(("Error", message, "red", client))
        self._redraw(Redraw.STATUS | (Redraw.NOTICES if notify else Redraw.NONE))

    def clear_edit_error(self) -> None:
        with self._lock:
            had, self._edit_error = self._edit_error, ""
        if had:
            self._redraw(Redraw.STATUS)

    def queue(self, title: str, body: str, color: str = "blue", client=None) -> None:
        """Queue a notice without asking for a redraw (the caller asks, with its other flags)."""
        with self._lock:
            self._queue.append((title, body, color, client))

    def notify(self, title: str, body: str, *, client=None, color: str = "blue") -> None:
        self.queue(title, body, color, client)
        self._redraw(Redraw.NOTICES)

    def flush(self) -> None:
        """Draw thread: send the queued notifications."""
        with self._lock:
            notices, self._queue = self._queue, []
        for title, body, color, client in notices:
            targets = [client] if client is not None else list(self._server.get_clients().values())
            for c in targets:
                try:
                    c.add_notification(title, body, auto_close_seconds=8.0, color=cast(Any, color))
                except Exception:  # a client that just left
                    log.debug("notification to a gone client dropped", exc_info=True)

    def notes(self) -> tuple[str, bool]:
        """(last refused edit, whether a session is being loaded), for the status panel."""
        with self._lock:
            return self._edit_error, self._switching()


__all__ = ["Notice", "Notices"]
