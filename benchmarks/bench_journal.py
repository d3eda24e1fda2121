"""The edit journal's cost, and planning under a continuous edit stream: journal off against
journal on, alternating on one Session in the same run.

Per mode and round:
- *throughput*: edits (obstacle moves) issued back to back for `--seconds`: the edits per
  second the session sustains (each one appended + fsynced when the journal is on);
- *stream*: edits at each of `--rates` per second (the issue's 300/s, and a drag's 20/s) for
  `--seconds`: replan latency
  edit → first global path of that edit's version (p50/p95/p99 over the versions that got
  one; stale versions are cancelled by design), and how many iterations finished;
- *settle*: the stream stops; seconds until the local plan (IterationFinished) of the last
  edit's version is published: what an operator waits for after letting go of a drag.

    python benchmarks/bench_journal.py [--scene stairs10] [--seconds 3] [--rates 300 20]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from hyperguider import Session
from hyperguider.session import GlobalPathReady, IterationFinished


class Probe:
    """Edit times per version and the first global path / local plan per version."""

    def __init__(self, session: Session) -> None:
        self.lock = threading.Lock()
        self.edited: dict[int, float] = {}
        self.global_at: dict[int, float] = {}
        self.local_at: dict[int, float] = {}
        self.cond = threading.Condition(self.lock)
        session.subscribe(self.on_event)

    def on_event(self, e) -> None:
        now = time.perf_counter()
        with self.cond:
            if isinstance(e, GlobalPathReady) and e.request == 1:
                self.global_at.setdefault(e.version, now)
            elif isinstance(e, IterationFinished):
                self.local_at.setdefault(e.version, now)
                self.cond.notify_all()


def _move(session: Session, oid: int, i: int) -> int:
    x = 0.8 + 0.6 * ((i * 0.618) % 1.0)
    y = -0.4 + 0.8 * ((i * 0.382) % 1.0)
    session.move_obstacle(oid, (x, y, 0.3))
    return session.state.version


def fsync_ms(folder: Path, n: int = 200) -> tuple[float, float]:
    """p50 and p99 of append + fsync of a 200-byte record in `folder`, now."""
    path = folder / "fsync-probe"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    times = []
    for _ in range(n):
        t = time.perf_counter()
        os.write(fd, b"x" * 200)
        os.fsync(fd)
        times.append(time.perf_counter() - t)
    os.close(fd)
    path.unlink()
    return float(np.percentile(times, 50) * 1e3), float(np.percentile(times, 99) * 1e3)


def _stream(session: Session, probe: Probe, oid: int, seconds: float, rate: float) -> dict:
    """Edits at `rate`/s for `seconds`, then wait for the last version's local plan."""
    with probe.lock:
        probe.edited.clear()
        probe.global_at.clear()
        probe.local_at.clear()
    period = 1.0 / rate
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < seconds:
        k += 1
        v = _move(session, oid, 10_000 + k)
        with probe.lock:
            probe.edited[v] = time.perf_counter()
        delay = t0 + k * period - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    stop = time.perf_counter()
    last = session.state.version
    with probe.cond:
        probe.cond.wait_for(lambda: last in probe.local_at, timeout=600)
        settle = probe.local_at.get(last, float("nan")) - stop
        lat = [probe.global_at[v] - t for v, t in probe.edited.items() if v in probe.global_at]
        iterations = sum(1 for v in probe.local_at if v in probe.edited and v != last)
    lat_ms = np.array(lat) * 1000 if lat else np.array([float("nan")])
    return {
        "rate": k / (stop - t0),
        "asked": rate,
        "globals": len(lat),
        "edits": k,
        "p50": float(np.percentile(lat_ms, 50)),
        "p95": float(np.percentile(lat_ms, 95)),
        "p99": float(np.percentile(lat_ms, 99)),
        "iterations": iterations,
        "settle": settle,
    }


def _round(session: Session, probe: Probe, oid: int, args, journal: bool, folder: Path) -> list:
    saver = session.autosave(folder / f"bench-{journal}.hgsession", journal=journal)
    try:
        session.wait(300)
        # throughput: back to back
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < args.seconds:
            n += 1
            _move(session, oid, n)
        throughput = n / (time.perf_counter() - t0)
        session.wait(300)
        rows = []
        for rate in args.rates:
            rows.append({"journal": journal, "throughput": throughput})
            rows[-1].update(_stream(session, probe, oid, args.seconds, rate))
    finally:
        saver.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[300.0, 20.0])
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    load = os.getloadavg()
    session = Session(args.scene, autoplan=True)
    session.wait(600)
    probe = Probe(session)
    oid = session.add_obstacle((1.0, 0.0, 0.3), (0.2, 0.2, 0.2))
    rows = []
    with tempfile.TemporaryDirectory(prefix="hg-bench-journal-") as tmp:
        for _ in range(args.rounds):
            for journal in (False, True):
                rows += _round(session, probe, oid, args, journal, Path(tmp))
                print(rows[-len(args.rates) :], file=sys.stderr, flush=True)
        sync = fsync_ms(Path(tmp))
    session.close()
    print(
        f"{datetime.date.today()}  {platform.node()}  {os.cpu_count()} cores  load "
        f"{load[0]:.1f} at start, {os.getloadavg()[0]:.1f} at end  scene {args.scene}  "
        f"{args.seconds:g} s per phase; append + fsync p50 {sync[0]:.2f} ms, p99 {sync[1]:.2f} ms"
    )
    print(
        "| journal | edits/s back to back | stream edits/s (asked) | global paths | replan p50 / "
        "p95 / p99 (ms) | iterations during stream | local plan after the stream stops (s) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {'on' if r['journal'] else 'off'} | {r['throughput']:.0f} | {r['rate']:.0f} "
            f"({r['asked']:g}) | "
            f"{r['globals']} of {r['edits']} | {r['p50']:.0f} / {r['p95']:.0f} / {r['p99']:.0f} | "
            f"{r['iterations']} | {r['settle']:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
