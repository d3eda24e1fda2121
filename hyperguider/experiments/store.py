"""The report folder's trial log: one JSON line per finished trial, appended and flushed as each
finishes, so that an interrupted batch keeps what it did and `--resume` skips it."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

TRIALS_FILE = "trials.jsonl"


class TrialLog:
    """Records of one report folder, by trial id (the last record of an id wins)."""

    def __init__(self, folder: Path, *, resume: bool) -> None:
        self.path = Path(folder) / TRIALS_FILE
        self.records: dict[str, dict] = {}
        if resume and self.path.exists():
            for line in self.path.read_text().splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by a kill: that trial runs again
                if isinstance(rec, dict) and "id" in rec:
                    self.records[rec["id"]] = rec
        elif self.path.exists():
            self.path.unlink()

    def finished(self, trial_id: str) -> dict | None:
        """The record of a trial that finished successfully (failed ones run again)."""
        rec = self.records.get(trial_id)
        return rec if rec is not None and rec.get("status") == "ok" else None

    def append(self, record: dict) -> None:
        self.records[record["id"]] = record
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "a") as f:
            f.write(json.dumps(record, separators=(",", ":")) + "\n")
            f.flush()
            os.fsync(f.fileno())


def run_batch(
    specs: list[dict],
    executor,
    log: TrialLog,
    *,
    progress: Callable[[dict, bool], None] | None = None,
) -> list[dict]:
    """Run the specs not yet finished in `log`, logging each record as it comes; returns one
    record per spec, in the specs' order. `progress(record, skipped)` is called per trial."""
    from .trial import TrialSpec

    ids = [TrialSpec.from_dict(s).id for s in specs]
    todo = []
    for spec, tid in zip(specs, ids, strict=True):
        rec = log.finished(tid)
        if rec is not None:
            if progress:
                progress(rec, True)
        else:
            todo.append(spec)
    for rec in _records(executor, todo):
        log.append(rec)
        if progress:
            progress(rec, False)
    return [log.records[tid] for tid in ids]


def _records(executor, specs: list[dict]) -> Iterator[dict]:
    if specs:
        yield from executor.run(specs)


def ok_results(records: Iterable[dict]) -> list[dict]:
    return [r["result"] for r in records if r["status"] == "ok"]
