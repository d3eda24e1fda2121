"""What one local-planner state costs, split by check: go1 on stairs10, one learning iteration
(the converged one: one global request) with the crawl and with the paper's gait, in one
process, so the crawl's cost is also given as a ratio to the paper gait's (its peer in the
same run, on the same loaded machine).

    python benchmarks/bench_state_cost.py [--scene stairs10] [--robot go1] [--repeat 1]
        [--json OUT] [--record OUT.pkl]

Two runs per gait: a plain one (the iteration's wall time and its planner thread's CPU time,
nothing wrapped) and an instrumented one in which every check below is wrapped to count its
calls and take its exclusive CPU time (a call's time less that of the wrapped calls inside
it), so the shares add up to the iteration. The wrappers cost a few microseconds a call:
take the split from the instrumented run, the totals from the plain one.

- collision: `RobotWorkspace.collide`, `collide_leg`, `self_collisions`, `near` (coal)
- IK: `RobotWorkspace.full_ik`, `stance_ik`, `chain_ik`, `leg_ik`
- balance: the centre of mass and its margin (`StateValidityChecker.com`, `_balance`,
  `balanced_position`'s own work)
- motion: the configurations between two states (`_motion`, `_motion_collision`'s own work)
- swing: the swing's way (`_swing_chain`, `_swing_samples`, the paper gait's `_check_swing`)
- state: the rest of a state's check (`check_crawl`, `check`: support, continuity, verdicts)
- gait: the propagation step (`LocalPlanner.propagate`: the crawl's body shifts, footholds)
- planner: the rest of the iteration (the trunk's pose over the terrain, the learning rule)

`--record` writes the crawl's accepted states and every verdict (pickle), to check that an
optimisation changed no result (compare two recordings with `--compare A B`).

Times are CPU seconds of the planner thread, and wall seconds: say whether it was loaded."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pickle
import platform
import sys
import time
from collections import defaultdict
from dataclasses import replace

import numpy as np

from hyperguider import Session
from hyperguider.planning import local_planner as lp_mod
from hyperguider.planning import validity
from hyperguider.planning.local_types import gait_params
from hyperguider.robot import _workspace

CATEGORIES = {
    "collision": [
        (_workspace.RobotWorkspace, "collide"),
        (_workspace.RobotWorkspace, "collide_leg"),
        (_workspace.RobotWorkspace, "self_collisions"),
        (_workspace.RobotWorkspace, "near"),
    ],
    "IK": [
        (_workspace.RobotWorkspace, "full_ik"),
        (_workspace.RobotWorkspace, "stance_ik"),
        (_workspace.RobotWorkspace, "chain_ik"),
        (_workspace.RobotWorkspace, "leg_ik"),
    ],
    "balance": [
        (validity.StateValidityChecker, "com"),
        (validity.StateValidityChecker, "_balance"),
        (validity.StateValidityChecker, "balanced_position"),
    ],
    "motion": [
        (validity.StateValidityChecker, "_motion"),
        (validity.StateValidityChecker, "_motion_collision"),
    ],
    "swing": [
        (validity.StateValidityChecker, "_swing_chain"),
        (validity.StateValidityChecker, "_swing_samples"),
        (validity.StateValidityChecker, "_check_swing"),
    ],
    "state": [
        (validity.StateValidityChecker, "check_crawl"),
        (validity.StateValidityChecker, "check"),
    ],
    "gait": [(lp_mod.LocalPlanner, "propagate")],
}


class _Meter:
    """Exclusive CPU time and calls per category, for wrapped functions on one thread."""

    def __init__(self) -> None:
        self.time: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.stack: list[float] = []  # child time accumulated per open call

    def wrap(self, owner, name: str, category: str) -> None:
        fn = getattr(owner, name, None)
        if fn is None:  # an older checkout without it
            return
        meter = self
        key = f"{owner.__name__}.{name}"

        def wrapped(*a, **k):
            t0 = time.thread_time()
            meter.stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                dt = time.thread_time() - t0
                child = meter.stack.pop()
                meter.time[category] += dt - child
                meter.calls[key] += 1
                if meter.stack:
                    meter.stack[-1] += dt

        setattr(owner, name, wrapped)

    def count(self, owner, name: str, label: str) -> None:
        fn = getattr(owner, name)
        meter = self

        def counted(*a, **k):
            meter.calls[label] += 1
            return fn(*a, **k)

        setattr(owner, name, counted)


def _run(scene: str, robot: str, gait: str, record: list | None = None) -> dict:
    """One iteration: states, requests, its wall time and its planner thread's CPU time."""
    cpu: list[float] = []
    solve = lp_mod.LocalPlanner.solve

    def timed(self, *a, **k):
        t0 = time.thread_time()
        try:
            return solve(self, *a, **k)
        finally:
            cpu.append(time.thread_time() - t0)

    lp_mod.LocalPlanner.solve = timed
    try:
        params = replace(gait_params(gait), time_budget_s=None)
        with Session(scene, robot, autoplan=False, params=params) as s:
            it = s.learn(1).iterations[-1]
            states = list(s.snapshot().result.states) if s.snapshot().result is not None else []
    finally:
        lp_mod.LocalPlanner.solve = solve
    if record is not None:
        record.extend(
            (st.position, st.rotation, np.asarray(st.joints), st.feet, st.on_surface, st.swing)
            for st in states
        )
    return {
        "states": len(states),
        "requests": int(it.requests),
        "wall_s": float(it.time_s),
        "cpu_s": float(sum(cpu)),
    }


def _instrumented(scene: str, robot: str, gait: str) -> dict:
    """The same iteration with every check wrapped: the split by category and call counts."""
    meter = _Meter()
    saved = []
    from hyperguider.robot._model import Quadruped

    targets = [(o, n, c) for c, fns in CATEGORIES.items() for o, n in fns]
    for owner, name, _ in targets:
        saved.append((owner, name, owner.__dict__.get(name)))
    saved.append((_workspace._PairModel, "touches", _workspace._PairModel.__dict__["touches"]))
    saved.append((Quadruped, "configuration", Quadruped.__dict__["configuration"]))
    for owner, name, category in targets:
        meter.wrap(owner, name, category)
    meter.count(_workspace._PairModel, "touches", "coal collision runs")
    meter.count(Quadruped, "configuration", "configurations built")
    try:
        row = _run(scene, robot, gait)
    finally:
        for owner, name, fn in saved:
            if fn is not None:
                setattr(owner, name, fn)
            elif name in owner.__dict__:  # wrapped where it was inherited
                delattr(owner, name)
    accounted = sum(meter.time.values())
    split = dict(meter.time)
    split["planner"] = max(0.0, row["cpu_s"] - accounted)
    row["split_s"] = {k: round(v, 4) for k, v in split.items()}
    row["calls"] = dict(meter.calls)
    return row


def _record(scene: str, robot: str, out: str) -> None:
    """The crawl's states and every verdict of one iteration, pickled."""
    log: list = []
    cc, c = validity.StateValidityChecker.check_crawl, validity.StateValidityChecker.check

    def rec(v):
        log.append(
            (
                str(v.reason),
                None if v.joints is None else np.array(v.joints, dtype=float),
                np.array(v.push, dtype=float),
                tuple(v.legs),
                [(x.point.copy(), x.normal.copy(), x.depth, x.link, x.leg) for x in v.contacts],
                None if v.landing is None else np.array(v.landing),
            )
        )
        return v

    validity.StateValidityChecker.check_crawl = lambda self, *a, **k: rec(cc(self, *a, **k))
    validity.StateValidityChecker.check = lambda self, *a, **k: rec(c(self, *a, **k))
    states: list = []
    try:
        row = _run(scene, robot, "crawl", states)
    finally:
        validity.StateValidityChecker.check_crawl, validity.StateValidityChecker.check = cc, c
    with open(out, "wb") as fh:
        pickle.dump({"states": states, "log": log, "requests": row["requests"]}, fh)
    print(f"recorded {len(states)} states, {len(log)} verdicts, {row['requests']} requests")


def _compare(a_path: str, b_path: str) -> None:
    """Exit 1 unless two recordings hold the same states and verdicts (floats within 1e-9)."""
    a, b = (pickle.load(open(p, "rb")) for p in (a_path, b_path))
    worst, exact = 0.0, True

    def same(x, y) -> None:
        nonlocal worst, exact
        if x is None or y is None:
            assert x is None and y is None
            return
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape
        if x.dtype == bool:
            assert (x == y).all()
            return
        exact = exact and np.array_equal(x, y)
        if x.size:
            worst = max(worst, float(np.abs(x - y).max()))

    try:
        assert a["requests"] == b["requests"], "requests differ"
        assert len(a["states"]) == len(b["states"]), "state counts differ"
        assert len(a["log"]) == len(b["log"]), "verdict counts differ"
        for sa, sb in zip(a["states"], b["states"], strict=True):
            for x, y in zip(sa[:5], sb[:5], strict=True):
                same(x, y)
            assert sa[5] == sb[5], "a swing leg differs"
        for la, lb in zip(a["log"], b["log"], strict=True):
            assert la[0] == lb[0] and la[3] == lb[3], f"verdict {la[0]!r} against {lb[0]!r}"
            for k in (1, 2, 5):
                same(la[k], lb[k])
            assert len(la[4]) == len(lb[4]), "contact counts differ"
            for ca, cb in zip(la[4], lb[4], strict=True):
                for k in range(3):
                    same(ca[k], cb[k])
                assert ca[3:] == cb[3:]
        assert worst < 1e-9, f"floats differ by {worst:.3g}"
    except AssertionError as exc:
        sys.exit(f"different: {exc}")
    n, m = len(a["states"]), len(a["log"])
    print(f"same: {n} states, {m} verdicts, byte-identical={exact}, largest difference {worst:.3g}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--robot", default="go1")
    ap.add_argument("--repeat", type=int, default=1, help="plain runs per gait (the best kept)")
    ap.add_argument("--json", help="append the rows as JSON lines here")
    ap.add_argument("--record", help="only record the crawl's states and verdicts here")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two recordings")
    args = ap.parse_args()
    if args.compare:
        _compare(*args.compare)
        return
    if args.record:
        _record(args.scene, args.robot, args.record)
        return
    print(
        f"# bench_state_cost  {datetime.date.today()}  {platform.platform()}  "
        f"cpus={os.cpu_count()}  load={os.getloadavg()[0]:.1f}  {args.robot} on {args.scene}"
    )
    rows = {}
    for gait in ("paper", "crawl"):
        _run(args.scene, args.robot, gait)  # warm: kernels, caches
        best = min(
            (_run(args.scene, args.robot, gait) for _ in range(max(1, args.repeat))),
            key=lambda r: r["cpu_s"],
        )
        best.update({k: v for k, v in _instrumented(args.scene, args.robot, gait).items()
                     if k in ("split_s", "calls")})  # fmt: skip
        best["gait"] = gait
        rows[gait] = best
    print()
    print("| gait | states | requests | iteration CPU s | wall s | CPU per state ms |")
    print("|---|---|---|---|---|---|")
    for r in rows.values():
        print(
            f"| {r['gait']} | {r['states']} | {r['requests']} | {r['cpu_s']:.2f} | "
            f"{r['wall_s']:.2f} | {1000 * r['cpu_s'] / max(r['states'], 1):.2f} |"
        )
    c, p = rows["crawl"], rows["paper"]
    print(
        f"\ncrawl / paper, same run: iteration CPU {c['cpu_s'] / p['cpu_s']:.2f}x, per state "
        f"{(c['cpu_s'] / c['states']) / (p['cpu_s'] / p['states']):.2f}x"
    )
    for r in rows.values():
        total = sum(r["split_s"].values())
        n = max(r["states"], 1)
        print(f"\n{r['gait']}: exclusive CPU per state (instrumented run, {total:.2f} s in all)")
        for k, v in sorted(r["split_s"].items(), key=lambda kv: -kv[1]):
            print(f"  {k:10s} {1e6 * v / n:7.0f} us  {100 * v / total:5.1f} %")
        print("  calls per state:")
        for k, v in sorted(r["calls"].items(), key=lambda kv: -kv[1]):
            print(f"    {k:42s} {v / n:6.2f}")
    if args.json:
        with open(args.json, "a") as fh:
            for r in rows.values():
                fh.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
