"""An asyncio loop on a daemon thread, for the small servers (the XR bridge, the token gate)
that the rest of the program, which has threads but no loop, starts and stops.

The server's coroutine gets the loop's stop event, calls `ready()` once it listens and
returns after the event is set; `start()` waits for that and hands back what went wrong
before it (a port in use), so the owner raises its own one-line error.
"""

from __future__ import annotations

import asyncio
import logging
import threading
from collections.abc import Awaitable, Callable

log = logging.getLogger(__name__)


class LoopThread:
    """Runs `main(stop)` on its own thread's event loop; `loop` is that loop once running."""

    def __init__(self, name: str, main: Callable[[asyncio.Event], Awaitable[None]]) -> None:
        self.name = name
        self.loop: asyncio.AbstractEventLoop | None = None
        self._main = main
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self, timeout: float = 30.0) -> BaseException | None:
        """Start the thread and wait until the coroutine called `ready()` (None) or failed
        before that (the exception)."""
        self._thread.start()
        self._ready.wait(timeout)
        return self._error

    def ready(self) -> None:
        """Called by the coroutine, on the loop, once it serves."""
        self._ready.set()

    def close(self, timeout: float = 5.0) -> None:
        """Set the stop event (from any thread) and wait for the loop to finish."""
        loop, stop = self.loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(stop.set)
            except RuntimeError:  # the loop closed in between
                pass
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)

    def _run(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as exc:  # before ready: start() hands it to the owner
            if not self._ready.is_set():
                self._error = exc
                self._ready.set()
            else:
                log.exception("%s: the event loop died", self.name)

    async def _serve(self) -> None:
        self.loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        await self._main(self._stop)
