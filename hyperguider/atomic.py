"""Atomic file replacement, shared by every writer of project files (session files, weight
files): a reader or a crash sees either the old complete file or the new one, never a mix.

It lives in the core (not in the session layer) so that the mapping layer's weight files and
the session layer's session files use the one fsyncing writer.
"""

from __future__ import annotations

import os
import tempfile
import threading
from pathlib import Path

from .errors import StorageError

# The lock per target file: threads of one process never write the same file at once, so the
# newest save is also the last rename.
_PATH_LOCKS: dict[str, threading.Lock] = {}
_PATH_LOCKS_GUARD = threading.Lock()


def _path_lock(path: Path) -> threading.Lock:
    key = os.path.abspath(path)
    with _PATH_LOCKS_GUARD:
        lock = _PATH_LOCKS.get(key)
        if lock is None:
            lock = _PATH_LOCKS[key] = threading.Lock()
        return lock


def atomic_write(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace `path` with `data` so that no reader or crash ever sees a partial file.

    A temporary file `.<name>.<pid>.<random>.tmp` beside `path` is written, flushed and
    fsynced, renamed over `path`, and the folder is fsynced. One left behind by a killed
    process (its pid no longer alive) is removed by the next write to the same path, so at most
    one stale temporary file exists per path. Raises StorageError on I/O failure.
    """
    path = Path(path)
    folder = path.parent
    with _path_lock(path):
        _remove_stale_temps(path)
        try:
            fd, tmp = tempfile.mkstemp(
                dir=folder, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp"
            )
        except OSError as exc:
            raise StorageError(f"{path}: cannot write the file: {os_reason(exc)}") from exc
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException as exc:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            if isinstance(exc, OSError):
                raise StorageError(f"{path}: cannot write the file: {os_reason(exc)}") from exc
            raise
        _fsync_dir(folder)


def os_reason(exc: OSError) -> str:
    """An OSError as a short reason: 'No space left on device (/path)'."""
    return f"{exc.strerror or exc}" + (f" ({exc.filename})" if exc.filename else "")


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # under the path lock no thread of ours is writing this path
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError, OverflowError):
        return True
    return True


def _temp_pid(path: Path, name: str) -> int | None:
    """The writer's pid when `name` is a temporary file of a write to `path`
    (`.<name>.<pid>.<random>.tmp`; the random part of mkstemp has no dots), else None."""
    prefix = f".{path.name}."
    if not (name.startswith(prefix) and name.endswith(".tmp")):
        return None
    parts = name[len(prefix) : -len(".tmp")].split(".")
    if len(parts) != 2 or not parts[0].isdigit() or not parts[1]:
        return None
    return int(parts[0])


def _remove_stale_temps(path: Path) -> None:
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return  # mkstemp will report the real problem
    for entry in entries:
        pid = _temp_pid(path, entry.name)
        if pid is None or _pid_alive(pid):
            continue
        try:
            os.unlink(entry.path)
        except OSError:
            pass


def temp_files(path: str | os.PathLike[str]) -> list[Path]:
    """Temporary files of writes to `path` currently in the folder (in progress or stale)."""
    path = Path(path)
    return sorted(
        p for p in path.parent.glob(f".{path.name}.*.tmp") if _temp_pid(path, p.name) is not None
    )


__all__ = ["atomic_write", "os_reason", "temp_files"]
