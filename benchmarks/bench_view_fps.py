"""Frames per second of the operator view in headless Chromium (software WebGL, 800 × 450,
pixel ratio 1)
with 0, 2,000 and 20,000 learned action weights on show, the camera orbiting; the app's
action-weights layer (one instanced glyph per cell, the heaviest TOP_ACTION_CELLS cells)
beside the peer it replaced in the same run (one arrow per weighted move, `add_arrows`).
Goal (issue 11): fps at 20,000 / fps at 0 >= 0.7.

    python benchmarks/bench_view_fps.py [--scene stairs10] [--counts 0 2000 20000]
        [--seconds 8] [--no-peer] [--no-robot]

Needs a Chromium (as hyperguider.browser finds one) and Playwright.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _browser_view import app_and_page, load1, machine, measure_fps, settle  # noqa: E402

from hyperguider.mapping import ACTIONS, ActionWeights, PositionWeights  # noqa: E402
from hyperguider.view import colormap  # noqa: E402


def fake_action_weights(standable: np.ndarray, n: int, seed: int = 0) -> ActionWeights:
    """`n` action weights as learning leaves them: a few moves each on standable cells."""
    rng = np.random.default_rng(seed)
    cells = np.argwhere(standable)
    per_cell = 3
    picked = cells[rng.choice(len(cells), size=min(len(cells), -(-n // per_cell)), replace=False)]
    keys = np.concatenate(
        [np.column_stack([picked, rng.integers(0, len(ACTIONS), len(picked))])] * per_cell
    )[:n]
    keys = np.unique(keys, axis=0)
    while len(keys) < n:  # duplicates dropped by unique: top up with fresh random moves
        extra = picked[rng.integers(0, len(picked), n - len(keys))]
        more = np.column_stack([extra, rng.integers(0, len(ACTIONS), len(extra))])
        keys = np.unique(np.concatenate([keys, more]), axis=0)
    keys = keys[:n]
    weights = ActionWeights()
    if n:
        weights.add_many(keys.astype(np.int64), rng.uniform(0.05, 2.0, len(keys)))
    return weights


def draw_peer(app, action: ActionWeights) -> None:
    """The layer as it was before issue 11: one arrow per weighted move."""
    keys, values = action.to_arrays()
    keys = np.asarray(keys, np.int64)
    spec = app.session.world.spec
    if len(keys) == 0:
        return
    a = spec.index_to_world(keys[:, :3])
    b = spec.index_to_world(keys[:, :3] + ACTIONS[keys[:, 3]])
    vs = spec.voxel_size
    handle = app.server.scene.add_arrows(
        "/map/actions",
        np.stack([a, a + 0.8 * (b - a)], axis=1).astype(np.float32),
        colors=colormap(values),
        shaft_radius=vs * 0.06,
        head_radius=vs * 0.15,
        head_length=vs * 0.3,
    )
    app.map_layer.handles["actions"] = handle


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--counts", type=int, nargs="+", default=[0, 2000, 20000])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--reps", type=int, default=2, help="rounds over the counts (interleaved)")
    ap.add_argument("--no-peer", action="store_true", help="skip the per-move arrows peer")
    ap.add_argument("--no-robot", action="store_true", help="hide the robot's meshes")
    args = ap.parse_args()
    rows = []
    with app_and_page(args.scene, learn_on_edit=0, width=800, height=450) as (app, page, client):
        if args.no_robot:
            app.set_layer("robot", False)
        settle(client, 2.0)
        measure_fps(page, client, app.session.scene, 3.0)  # warm-up: meshes, shaders compiled
        standable = app.session.snapshot().standable.cells
        for rep in range(args.reps):
            for n in args.counts:
                action = fake_action_weights(standable, n)
                app.session.set_weights(PositionWeights(), action)
                assert app.wait_drawn(600)
                settle(client, 2.0)
                glyphs = app.map_layer.counts.get("actions", 0)
                fps = measure_fps(page, client, app.session.scene, args.seconds)
                rows.append(("glyphs (ours)", n, glyphs, fps, load1()))
                print(rep, rows[-1], flush=True)
                if not args.no_peer and n:
                    draw_peer(app, action)
                    settle(client, 3.0)
                    fps = measure_fps(page, client, app.session.scene, args.seconds)
                    rows.append(("arrows per move (before)", n, n, fps, load1()))
                    print(rep, rows[-1], flush=True)
    cases: dict[tuple[str, int], list] = {}
    for mode, n, objects, fps, load in rows:
        cases.setdefault((mode, n), []).append((objects, fps, load))
    base = float(np.median([fps for _, fps, _ in cases[("glyphs (ours)", 0)]]))
    print(f"\n{args.scene}, robot {'hidden' if args.no_robot else 'shown'}, {machine()}\n")
    print(
        "| layer | action weights | objects drawn | fps (median; each round) | "
        "fps / fps at 0 | load (1 min) |"
    )
    print("|---|---|---|---|---|---|")
    for (mode, n), got in cases.items():
        fps = float(np.median([f for _, f, _ in got]))
        each = ", ".join(f"{f:.2f}" for _, f, _ in got)
        loads = ", ".join(f"{ld:.1f}" for _, _, ld in got)
        print(
            f"| {mode} | {n:,} | {got[0][0]:,} | {fps:.2f} ({each}) | {fps / base:.2f} | {loads} |"
        )


if __name__ == "__main__":
    main()
