"""Bringing a file in from the browser (viser's upload button): a scene TOML (alone, or in a
zip with the meshes and scans it names), a scan file, or a saved session.

Every upload is checked like any other input before anything changes: the size a client
declares is checked before viser buffers a byte (`MAX_UPLOAD_BYTES`), and a client that sends
more than it declared is cut off; a zip is unpacked only if it is small enough unpacked
(`MAX_UNPACKED_BYTES`, `MAX_ZIP_MEMBERS`), with no member outside its folder; then the file
goes through the same loader the CLI uses (`load_scene`, `file_scene`, `read_session_file`).
A bad file is one line in the status and a notice to the client that sent it; the open
session stays as it was and the file is not kept.

Where uploads go: a scene and its files into a new folder export_dir/uploads/<name>-<time>-<id>/
(kept while it is the open scene, so a saved session can name it); a session beside the ones
the app saves, as export_dir/upload-<name>-<time>-<id>.hgsession. The upload travels over
viser's websocket, the same one that carries every other edit: off loopback it passes the
token gate (docs/security.md).
"""

from __future__ import annotations

import io
import logging
import re
import shutil
import tempfile
import time
import zipfile
from pathlib import Path
from typing import Any, cast

import viser
from viser import _messages

from ..errors import HyperGuiderError, SessionError
from ..scene import file_scene, load_scene
from ..scene._scan_formats import SCAN_SUFFIXES
from ._files import SESSION_SUFFIX
from ._hosts import UploadHost

log = logging.getLogger(__name__)

MAX_UPLOAD_BYTES = 128 * 1024 * 1024
"""The largest file a browser may send (viser holds an upload in memory until it is whole)."""
MAX_UNPACKED_BYTES = 512 * 1024 * 1024
"""The most a zip may hold unpacked (its members' declared sizes, which unpacking enforces)."""
MAX_ZIP_MEMBERS = 1000
KINDS = ".toml (a scene), .zip (a scene with its files), a scan file, or .hgsession"


class Uploads:
    """The upload button and the checks in front of viser's upload handling."""

    def __init__(self, host: UploadHost, inputs) -> None:
        self.host = host
        self.button = inputs.upload_button(
            "Upload scene / scan / session",
            icon=viser.Icon.UPLOAD,
            hint=f"{KINDS}; at most {MAX_UPLOAD_BYTES // 2**20} MiB",
        )
        self.on_upload = host.guard("upload", self._uploaded)
        """What viser calls with a finished upload (errors become the usual notice)."""
        self.button.on_upload(self.on_upload)
        self.refused = 0
        """Transfers refused for their size (tests read it)."""
        server_gui = host.server.gui
        self._states = server_gui._current_file_upload_states
        self._start = server_gui._handle_file_transfer_start
        self._part = server_gui._handle_file_transfer_part
        ws = host.server._websock_server
        ws.unregister_handler(_messages.FileTransferStartUpload, self._start)
        ws.register_handler(_messages.FileTransferStartUpload, self._on_start)
        ws.unregister_handler(_messages.FileTransferPart, self._part)
        ws.register_handler(_messages.FileTransferPart, self._on_part)

    # ------------------------------------------------------------------ transfer checks
    def _on_start(self, client_id: int, message: _messages.FileTransferStartUpload) -> None:
        size, parts = message.size_bytes, message.part_count
        ok = (
            isinstance(size, int)
            and isinstance(parts, int)
            and 0 <= size <= MAX_UPLOAD_BYTES
            and 0 <= parts <= max(size, 1)
        )
        if not ok:
            self._refuse(client_id, message.filename, f"declares {size!r} bytes")
            return
        self._start(cast(Any, client_id), message)

    def _on_part(self, client_id: int, message: _messages.FileTransferPart) -> None:
        state = self._states.get(message.transfer_uuid)
        if state is not None and (
            state["client_id"] != client_id
            or state["transferred_bytes"] + len(message.content) > state["total_bytes"]
        ):
            self._states.pop(message.transfer_uuid, None)  # the buffered parts are dropped
            self._refuse(client_id, state["filename"], "sent more than it declared")
            return
        self._part(cast(Any, client_id), message)

    def _refuse(self, client_id: int, name, why: str) -> None:
        self.refused += 1
        shown = str(name)[:80]
        log.warning("refused client %s's upload %r: %s", client_id, shown, why)
        client = self.host.server.get_clients().get(client_id)
        limit = f"{MAX_UPLOAD_BYTES // 2**20} MiB"
        self.host.report_error(f"upload {shown}: {why} (limit {limit})", client=client)

    # ------------------------------------------------------------------ the file
    def _uploaded(self, event) -> None:
        f = event.target.value
        self.accept(f.name, f.content, client=event.client)

    def accept(self, name: str, content: bytes, *, client=None) -> str:
        """Take one uploaded file: open its scene or resume its session; returns what was
        done. HyperGuiderError (one line) for a bad file, and then nothing has changed."""
        stem, suffix = _safe_name(name)
        if len(content) > MAX_UPLOAD_BYTES:
            raise SessionError(f"{name}: {len(content)} bytes is over the upload limit")
        if suffix == SESSION_SUFFIX:
            return self._session(stem, content, Path(name).name, client)
        if suffix not in (".toml", ".zip", *SCAN_SUFFIXES):
            raise SessionError(f"{name}: not a file the app opens ({KINDS})")
        uploads = self.host.export_dir / "uploads"
        try:
            uploads.mkdir(parents=True, exist_ok=True)
            folder = Path(tempfile.mkdtemp(prefix=f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}-",
                                           dir=uploads))  # fmt: skip
        except OSError as exc:
            raise SessionError(f"{name}: cannot store the upload: {exc}") from exc
        try:
            if suffix == ".zip":
                scene = load_scene(_unzip(name, content, folder))
            elif suffix == ".toml":
                (folder / f"{stem}.toml").write_bytes(content)
                scene = load_scene(folder / f"{stem}.toml")
            else:
                (folder / f"{stem}{suffix}").write_bytes(content)
                scene = file_scene(folder / f"{stem}{suffix}")
        except BaseException as exc:
            shutil.rmtree(folder, ignore_errors=True)
            if isinstance(exc, HyperGuiderError):
                raise _renamed(exc, str(folder) + "/", "") from None
            if isinstance(exc, OSError):
                raise SessionError(f"{name}: cannot store the upload: {exc}") from exc
            raise
        self.host.switch(scene=scene)
        self.host.notify("Upload", f"opening the scene {scene.name!r} from {name}", client=client)
        return f"scene {scene.name}"

    def _session(self, stem: str, content: bytes, shown: str, client) -> str:
        root = self.host.export_dir
        root.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(
            SESSION_SUFFIX, f"upload-{stem}-{time.strftime('%Y%m%d-%H%M%S')}-", root
        )
        path = Path(name)
        with open(fd, "wb") as f:
            f.write(content)
        try:
            self.host.load(path)
        except BaseException as exc:
            path.unlink(missing_ok=True)
            if isinstance(exc, HyperGuiderError):
                raise _renamed(exc, str(path), shown) from None
            raise
        self.host.notify("Upload", f"resumed the session {path.name}", client=client)
        return f"session {path.name}"


def _renamed(exc: HyperGuiderError, stored: str, shown: str) -> HyperGuiderError:
    """`exc` naming the file as the operator sent it, not where the app stored it."""
    return type(exc)(str(exc).replace(stored, shown))


def _safe_name(name) -> tuple[str, str]:
    """(stem, lower-case suffix) of a client's file name, reduced to safe characters."""
    if not isinstance(name, str) or not name.strip():
        raise SessionError("an upload needs a file name")
    base = Path(name.replace("\\", "/")).name
    p = Path(base)
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", p.stem)[:60].strip("._") or "upload"
    return stem, p.suffix.lower()


def _unzip(name: str, content: bytes, folder: Path) -> Path:
    """Unpack a scene zip into `folder`; the one scene TOML in it."""
    try:
        zf = zipfile.ZipFile(io.BytesIO(content))
        infos = zf.infolist()
    except (zipfile.BadZipFile, ValueError) as exc:
        raise SessionError(f"{name}: not a zip file ({exc})") from None
    if len(infos) > MAX_ZIP_MEMBERS:
        raise SessionError(f"{name}: {len(infos)} members, more than {MAX_ZIP_MEMBERS}")
    total = sum(i.file_size for i in infos)
    if total > MAX_UNPACKED_BYTES:
        raise SessionError(f"{name}: unpacks to {total} bytes, over {MAX_UNPACKED_BYTES}")
    root = folder.resolve()
    tomls = []
    with zf:
        for info in infos:
            target = (root / info.filename).resolve()
            if root not in target.parents:
                raise SessionError(f"{name}: member {info.filename[:80]!r} is outside the zip")
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                with zf.open(info) as src, open(target, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            except (zipfile.BadZipFile, NotImplementedError, RuntimeError) as exc:
                raise SessionError(f"{name}: member {info.filename[:80]!r}: {exc}") from None
            if target.suffix.lower() == ".toml":
                tomls.append(target)
    if len(tomls) != 1:
        found = ", ".join(t.name for t in tomls) or "none"
        raise SessionError(f"{name}: a scene zip holds exactly one .toml scene file ({found})")
    return tomls[0]


__all__ = ["MAX_UNPACKED_BYTES", "MAX_UPLOAD_BYTES", "MAX_ZIP_MEMBERS", "Uploads"]
