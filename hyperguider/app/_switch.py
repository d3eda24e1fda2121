"""Swapping sessions: another scene, robot or voxel size is a new Session built in the
background while the old one stays on show; errors keep the old one."""

from __future__ import annotations

import logging
import threading

from ..errors import HyperGuiderError, SessionError
from ..session import Session
from ._edit_layer import finite_vector

log = logging.getLogger(__name__)


class SessionSwitching:
    """Mixed into OperatorApp, which provides `session`, `install` and the error reporting."""

    session: Session

    def install(self, session: Session) -> None:  # provided by OperatorApp
        raise NotImplementedError

    def report_error(self, message: str, *, notify: bool = True, client=None) -> None:
        raise NotImplementedError

    def _set_switching(self, on: bool) -> bool:  # provided by OperatorApp
        raise NotImplementedError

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
        old = self.session
        scene = scene or old.scene.name
        if voxel_size is not None:
            voxel_size = float(finite_vector([voxel_size], 1, "voxel size")[0])
        if not self._set_switching(True):
            raise SessionError("a scene is already being loaded")

        def build() -> None:
            try:
                new = Session(scene, robot, voxel_size=voxel_size)
            except HyperGuiderError as exc:
                self.report_error(f"switch: {exc}")
                return
            except Exception as exc:
                log.exception("switching scene failed")
                self.report_error(f"switch: internal error {exc}")
                return
            finally:
                self._set_switching(False)
            self.install(new)
            old.close()

        t = threading.Thread(target=build, name="hyperguider-switch", daemon=True)
        t.start()
        if wait:
            t.join()
        return t


__all__ = ["SessionSwitching"]
