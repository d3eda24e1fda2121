"""Swapping sessions: another scene, robot or voxel size is a new Session built in the
background while the old one stays on show; errors keep the old one."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from ..errors import HyperGuiderError, SessionError
from ..session import Session
from ._edit_layer import finite_vector
from ._redraw import Redraw

log = logging.getLogger(__name__)


class SessionSwitcher:
    """Swaps the app's session. Handed the current-session getter, the app's `install`, its
    error report and redraw (not the app); it owns whether a switch is under way."""

    def __init__(
        self,
        current: Callable[[], Session],
        install: Callable[[Session], None],
        report_error: Callable[[str], None],
        redraw: Callable[[Redraw], None],
    ) -> None:
        self._current = current
        self._install = install
        self._report_error = report_error
        self._redraw = redraw
        self._lock = threading.Lock()
        self._switching = False

    @property
    def switching(self) -> bool:
        """Whether a new session is being built (the status panel says so)."""
        with self._lock:
            return self._switching

    def _set_switching(self, on: bool) -> bool:
        with self._lock:
            if on and self._switching:
                return False
            self._switching = on
        self._redraw(Redraw.STATUS)
        return True

    def switch(
        self,
        scene=None,
        robot: str | None = None,
        voxel_size: float | None = None,
        *,
        wait: bool = False,
    ) -> threading.Thread:
        """Build a new Session (another scene, robot or voxel size) in the background and swap it
        in; the old one is closed. Errors keep the old session and are reported."""
        old = self._current()
        scene = scene or old.scene.name
        if voxel_size is not None:
            voxel_size = float(finite_vector([voxel_size], 1, "voxel size")[0])
        if not self._set_switching(True):
            raise SessionError("a scene is already being loaded")

        def build() -> None:
            try:
                new = Session(scene, robot, voxel_size=voxel_size)
            except HyperGuiderError as exc:
                self._report_error(f"switch: {exc}")
                return
            except Exception as exc:
                log.exception("switching scene failed")
                self._report_error(f"switch: internal error {exc}")
                return
            finally:
                self._set_switching(False)
            self._install(new)
            old.close()

        t = threading.Thread(target=build, name="hyperguider-switch", daemon=True)
        t.start()
        if wait:
            t.join()
        return t


__all__ = ["SessionSwitcher"]
