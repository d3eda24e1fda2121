"""Saving, loading and exporting from the app: session files, screenshots, the offline HTML
snapshot and the path document, all into the export folder."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import viser

from ..errors import SessionError
from ..session import Session, resume_into, save_session
from . import _export
from ._redraw import Redraw

SESSION_SUFFIX = ".hgsession"
"""Saved sessions in the export folder end so (one file each, see docs/sessions.md)."""


def _stamp() -> str:
    return time.strftime("%Y%m%d-%H%M%S") + f"-{int(time.time() * 1000) % 1000:03d}"


class SessionFiles:
    """Files the operator writes, into the export folder. Handed the session getter, the
    server's `as_html`, the folder and redraw (not the app); the app offers its methods as
    its own (`app.save`, `app.export_path`, ...)."""

    def __init__(
        self,
        session: Callable[[], Session],
        as_html: Callable[[], str],
        export_dir: Path,
        redraw: Callable[[Redraw], None],
    ) -> None:
        self._session = session
        self._as_html = as_html
        self.export_dir = Path(export_dir)
        self._redraw = redraw

    @property
    def session(self) -> Session:
        """The session on show now."""
        return self._session()

    def saved_sessions(self) -> list[str]:
        """Names of the session files in the export folder."""
        if not self.export_dir.is_dir():
            return []
        return sorted(p.name for p in self.export_dir.glob(f"*{SESSION_SUFFIX}"))

    def save(self, name: str | None = None) -> Path:
        """Save the session (state, weights, last result) atomically into
        export_dir/<name>.hgsession (format: docs/sessions.md); returns the file."""
        stem = name or f"session-{self.session.scene.name}-{_stamp()}"
        path = self.export_dir / f"{stem}{SESSION_SUFFIX}"
        self.export_dir.mkdir(parents=True, exist_ok=True)
        save_session(self.session, path)
        self._redraw(Redraw.SAVED)
        return path

    def load(self, path: str | Path) -> None:
        """Resume a session file of the export folder into the open session."""
        path = Path(path).resolve()
        root = self.export_dir.resolve()
        if root not in path.parents and path != root:
            raise SessionError(f"{path}: sessions load only from the export folder {root}")
        resume_into(self.session, path)

    def _offer(self, client: viser.ClientHandle | None, path: Path) -> None:
        """Send a written file to the client that asked for it: the browser saves it at once
        (no link left in a notification); the file stays in the export folder too."""
        if client is not None:
            client.send_file_download(path.name, path.read_bytes(), save_immediately=True)

    def screenshot(
        self, client: viser.ClientHandle | None, width: int | None = None, height: int | None = None
    ) -> Path:
        """PNG of `client`'s own view into export_dir, offered as a download (blocks)."""
        if client is None:
            raise SessionError("a screenshot needs a connected browser")
        cam = client.camera
        w = int(width or cam.image_width or 1280)
        h = int(height or cam.image_height or 720)
        img = client.get_render(height=h, width=w, transport_format="png", timeout=60.0)
        path = _export.write_png(img, self.export_dir / f"screenshot-{_stamp()}.png")
        self._offer(client, path)
        return path

    def export_html(self, client: viser.ClientHandle | None = None) -> Path:
        """The scene as drawn now, as one self-contained offline HTML file."""
        path = self.export_dir / f"scene-{self.session.scene.name}-{_stamp()}.html"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self._as_html())
        self._offer(client, path)
        return path

    def export_path(self, client: viser.ClientHandle | None = None, suffix: str = ".json") -> Path:
        """The latest plan into export_dir: .json (`hyperguider-path`) or .mcap (Foxglove)."""
        session = self.session
        path = session.export(self.export_dir / f"path-{session.scene.name}-{_stamp()}{suffix}")
        self._offer(client, path)
        return path


__all__ = ["SESSION_SUFFIX", "SessionFiles"]
