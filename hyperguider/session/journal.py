"""The edit journal: every edit a session accepts is appended and fsynced to a file beside the
session file before the edit becomes visible, so a kill at any moment loses no edit that a
client was shown. The session file (the snapshot) is still written as before; a session resumes
from the snapshot plus the journal's records after it, and each snapshot clears the journal.

File layout (`<session file>.journal`): a sequence of records, each

    [u32 little-endian payload length][u32 CRC-32 of the payload][payload: UTF-8 JSON object]

The first record is the header `{"format": "hyperguider-journal", "version": 1, "id": ...}`;
the id ties the journal to the snapshot that names it (a snapshot of another run, or a copied
file, never replays a stranger's journal). Every later record carries `seq`, counting up by one.
A record whose length runs past the end of the file, whose checksum does not match or whose
payload is not JSON is a torn tail (a crash mid-append, a power cut): it and anything after it
are dropped on reading. Measured on this machine's ext4 disk an append + fsync of a 200-byte
record takes 0.16 ms (p99 0.3 ms) on a quiet disk and 4 ms (p99 12 ms) while other jobs write;
each edit syncs on its own, under the session's lock, so nothing shows an edit before it is on
disk (docs/benchmarks.md has the throughput this allows).
"""

from __future__ import annotations

import json
import os
import struct
import threading
import uuid
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..atomic import atomic_write, os_reason
from ..errors import StorageError

JOURNAL_FORMAT = "hyperguider-journal"
JOURNAL_VERSION = 1
JOURNAL_SUFFIX = ".journal"
MAX_RECORD_BYTES = 256 * 1024 * 1024
"""A record longer than this is treated as damage (a session file has the same limit)."""
_FRAME = struct.Struct("<II")


def journal_path(session_file: str | os.PathLike[str]) -> Path:
    """Where the journal of a session file lives: beside it, `<name>.journal`."""
    p = Path(session_file)
    return p.with_name(p.name + JOURNAL_SUFFIX)


def frame(record: dict[str, Any]) -> bytes:
    """One record as it is written: length, checksum, JSON payload."""
    payload = json.dumps(record, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return _FRAME.pack(len(payload), zlib.crc32(payload)) + payload


@dataclass
class JournalContents:
    """What `read_journal` found."""

    id: str | None
    """The journal's id from its header; None when the header is missing or damaged."""
    records: list[dict[str, Any]] = field(default_factory=list)
    """The intact records after the header, in file order."""
    torn_bytes: int = 0
    """Bytes dropped at the end (a torn or damaged tail); 0 for a clean file."""
    problem: str = ""
    """Why the tail was dropped ('' for a clean file)."""


def read_journal(path: str | os.PathLike[str]) -> JournalContents:
    """Read a journal, dropping a torn tail. A missing file reads as an empty journal with no
    id; an unreadable one raises StorageError."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return JournalContents(id=None)
    except OSError as exc:
        raise StorageError(f"{path}: cannot read the journal: {os_reason(exc)}") from exc
    out = JournalContents(id=None)
    at = 0
    while at < len(data):
        problem, record, size = _parse_one(data, at)
        if problem:
            out.torn_bytes, out.problem = len(data) - at, problem
            break
        if at == 0:
            if record.get("format") != JOURNAL_FORMAT or not isinstance(record.get("id"), str):
                out.torn_bytes, out.problem = len(data), "no journal header"
                break
            out.id = record["id"]
        elif isinstance(record.get("seq"), int) and not isinstance(record.get("seq"), bool):
            out.records.append(record)
        else:
            out.torn_bytes, out.problem = len(data) - at, "a record without a sequence number"
            break
        at += size
    return out


def _parse_one(data: bytes, at: int) -> tuple[str, dict, int]:
    if len(data) - at < _FRAME.size:
        return "a record header cut short", {}, 0
    length, crc = _FRAME.unpack_from(data, at)
    start = at + _FRAME.size
    if length > MAX_RECORD_BYTES or start + length > len(data):
        return "a record cut short", {}, 0
    payload = data[start : start + length]
    if zlib.crc32(payload) != crc:
        return "a record whose checksum does not match", {}, 0
    try:
        record = json.loads(payload)
    except (UnicodeDecodeError, ValueError, RecursionError):
        return "a record that is not JSON", {}, 0
    if not isinstance(record, dict):
        return "a record that is not an object", {}, 0
    return "", record, _FRAME.size + length


class Journal:
    """An open journal file: `append` writes and fsyncs one record; `compact(seq)` drops the
    records a durable snapshot now covers. Thread-safe; the Session calls `append` under its
    own lock, so records are in edit order."""

    def __init__(self, path: str | os.PathLike[str], *, seq: int = 0) -> None:
        self.path = Path(path)
        self.id = uuid.uuid4().hex
        """Written in the header and in every snapshot that this journal continues."""
        self._lock = threading.Lock()
        self._seq = int(seq)
        self._header = frame(
            {"format": JOURNAL_FORMAT, "version": JOURNAL_VERSION, "id": self.id}
        )
        self._pending: list[tuple[int, bytes]] = []  # records no snapshot covers yet
        self.appends = 0
        """Records appended so far."""
        self._fd = -1
        self._open(self._header)

    @property
    def seq(self) -> int:
        """The sequence number of the last record appended (0 before the first)."""
        with self._lock:
            return self._seq

    def append(self, record: dict[str, Any]) -> int:
        """Write `record` (a JSON object) and fsync it; its sequence number. StorageError (and
        nothing written) when the disk refuses."""
        with self._lock:
            if self._fd < 0:
                raise StorageError(f"{self.path}: the journal is closed")
            seq = self._seq + 1
            data = frame({"seq": seq, **record})
            at = self._size
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(self._fd, view) :]
                os.fsync(self._fd)
            except OSError as exc:
                try:  # leave no half record behind for the next append to follow
                    os.ftruncate(self._fd, at)
                except OSError:
                    pass  # the reader drops a torn tail anyway
                raise StorageError(
                    f"{self.path}: cannot write the journal: {os_reason(exc)}"
                ) from exc
            self._seq = seq
            self._size += len(data)
            self._pending.append((seq, data))
            self.appends += 1
            return seq

    def compact(self, covered: int) -> None:
        """Drop the records with seq <= `covered` (a snapshot holding them is durable)."""
        with self._lock:
            if self._fd < 0:
                return
            keep = [(s, d) for s, d in self._pending if s > covered]
            if len(keep) == len(self._pending) and keep:
                return
            if not keep:
                try:
                    os.ftruncate(self._fd, len(self._header))
                    os.fsync(self._fd)
                except OSError as exc:
                    raise StorageError(
                        f"{self.path}: cannot clear the journal: {os_reason(exc)}"
                    ) from exc
                self._size = len(self._header)
            else:  # edits arrived while the snapshot was written: keep exactly those
                os.close(self._fd)
                self._fd = -1
                self._open(self._header + b"".join(d for _, d in keep))
            self._pending = keep

    def close(self) -> None:
        with self._lock:
            if self._fd >= 0:
                os.close(self._fd)
                self._fd = -1

    def _open(self, content: bytes) -> None:
        atomic_write(self.path, content)
        self._size = len(content)
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            raise StorageError(f"{self.path}: cannot open the journal: {os_reason(exc)}") from exc


__all__ = [
    "JOURNAL_FORMAT",
    "Journal",
    "JournalContents",
    "frame",
    "journal_path",
    "read_journal",
]
