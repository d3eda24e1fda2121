"""Drag responsiveness in a real browser: headless Chromium drags the goal gizmo of the
operator app (`hyperguider serve`'s app, learning on each committed edit), 20 drags of
0.15 m along x, back and forth; per drag, the time from the last pose update the server got
to the committed plan on screen (the first frame the page drew after the app drew the new
result), and to the app's draw alone; p50 and p95. The peer in the same run: the time the
session alone takes from the same commit to its first iteration (no browser, no drawing).

    python benchmarks/bench_drag_latency.py [--scene stairs10] [--drags 20] [--no-robot]
    python benchmarks/bench_drag_latency.py --headless  # the same drags into the app's gizmo
        handler, no browser (and the first preview's latency)

Needs a Chromium (as hyperguider.browser finds one) and Playwright.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _browser_view import app_and_page, load1, machine, settle  # noqa: E402

from hyperguider.app import OperatorApp, free_port  # noqa: E402
from hyperguider.app._export import project  # noqa: E402
from hyperguider.session import IterationFinished, PreviewReady  # noqa: E402


def _wait(pred, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


class Recorder:
    """Wall-clock times of the app's drag callbacks, result draws and committed iterations."""

    def __init__(self, app) -> None:
        self.lock = threading.Lock()
        self.updates: list[tuple[float, str]] = []
        self.drawn: list[tuple[float, int]] = []
        self.iterations: list[tuple[float, int]] = []
        drag, draw_result = app.edit_layer.drag, app.painter.draw_result

        def on_drag(key, position, wxyz, phase="update"):
            with self.lock:
                self.updates.append((time.time(), phase))
            return drag(key, position, wxyz, phase)

        def on_draw(snap):
            before = app.painter.drawn_result
            draw_result(snap)
            after = app.painter.drawn_result
            if after is not before and after is not None:
                with self.lock:
                    self.drawn.append((time.time(), after.version))

        def on_event(ev):
            if isinstance(ev, IterationFinished):
                with self.lock:
                    self.iterations.append((time.time(), ev.version))

        app.edit_layer.drag = on_drag
        app.painter.draw_result = on_draw
        app.session.subscribe(on_event)


def one_drag(page, client, app, sign: float) -> bool:
    """Grab the goal gizmo's x arrow and pull it 0.15 m; False when no grab took."""
    goal = np.array(app.session.state.goal.position)
    s = app.edit_layer.scale
    gizmo = app.edit_layer.gizmos["goal"]
    for frac in (0.55, 0.7, 0.4):
        tip = goal + [frac * s, 0, 0]
        a, b = project(client.camera, np.array([tip, tip + [sign * 0.15, 0, 0]]))
        page.mouse.move(*a)
        page.mouse.down()
        page.mouse.move(*(a + (b - a) / 6))
        if _wait(lambda: "goal" in app.edit_layer.dragging, 20.0):
            page.mouse.move(*b, steps=8)
            _wait(lambda: abs(gizmo.position[0] - goal[0]) > 0.1, 30.0)
            page.mouse.up()
            return _wait(lambda: "goal" not in app.edit_layer.dragging, 30.0)
        page.mouse.up()
    return False


def headless(scene: str, drags: int) -> None:
    """The drags as the gizmo callback delivers them (10 updates at 60 Hz, then the end at the
    last pose), into the app without a browser: last update → committed result drawn by the
    app, and first update → first preview."""
    app = OperatorApp(scene, port=free_port(), learn_on_edit=10)  # as `hyperguider serve`
    try:
        assert app.wait_drawn(900)
        rec = Recorder(app)
        previews: list[float] = []
        app.session.subscribe(
            lambda ev: previews.append(time.time()) if isinstance(ev, PreviewReady) else None
        )
        goal = np.asarray(app.session.state.goal.position, float)
        drawn_s, preview_s, loads = [], [], []
        for k in range(drags):
            v0 = app.session.state.version
            sign = 1.0 if k % 2 == 0 else -1.0
            start = goal if k % 2 == 0 else goal + [0.15, 0, 0]
            previews.clear()
            app.edit_layer.drag("goal", start, (1, 0, 0, 0), "start")
            t_first = time.time()
            for i in range(1, 11):
                pose = start + [sign * 0.015 * i, 0, 0]
                app.edit_layer.drag("goal", pose, (1, 0, 0, 0), "update")
                t_last = time.time()
                time.sleep(1 / 60)
            app.edit_layer.drag("goal", pose, (1, 0, 0, 0), "end")
            ok = _wait(
                lambda v0=v0: any(v > v0 for _, v in rec.drawn) and app.session.wait(0), 600
            )
            with rec.lock:
                t_draw = min((t for t, v in rec.drawn if v > v0), default=None)
            if not ok or t_draw is None:
                print(f"drag {k + 1}: no committed result drawn", flush=True)
                continue
            drawn_s.append(t_draw - t_last)
            preview_s.append(min(previews, default=float("nan")) - t_first)
            loads.append(load1())
            print(
                f"drag {k + 1}: drawn {drawn_s[-1]:.2f} s after the last update, first preview "
                f"{preview_s[-1] * 1000:.0f} ms after the first, load {loads[-1]:.1f}",
                flush=True,
            )
    finally:
        app.close()
    print(f"\n{scene}, headless (the app's gizmo handler), {machine()}")
    print(f"{len(drawn_s)} of {drags} drags\n")
    print("| | p50 | p95 | max |")
    print("|---|---|---|---|")
    print(
        f"| last pose update → committed plan drawn by the app "
        f"| {np.percentile(drawn_s, 50):.2f} s | {np.percentile(drawn_s, 95):.2f} s "
        f"| {max(drawn_s):.2f} s |"
    )
    ms = [1000 * x for x in preview_s]
    print(
        f"| first pose update → first preview | {np.percentile(ms, 50):.0f} ms "
        f"| {np.percentile(ms, 95):.0f} ms | {max(ms):.0f} ms |"
    )
    print(f"\nload (1 min) during the drags: {min(loads):.1f}–{max(loads):.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--drags", type=int, default=20)
    ap.add_argument("--no-robot", action="store_true", help="hide the robot's meshes")
    ap.add_argument("--headless", action="store_true", help="no browser: the app's handler")
    args = ap.parse_args()
    if args.headless:
        headless(args.scene, args.drags)
        return
    on_screen, drawn_s, session_s, loads, misses = [], [], [], [], 0
    with app_and_page(args.scene, learn_on_edit=10) as (app, page, client):
        if args.no_robot:
            app.set_layer("robot", False)
        goal = np.asarray(app.session.state.goal.position, float)
        settle(client, 2.0)  # the page has loaded (it resets its camera when it has)
        eye = goal + (-0.8, -1.4, 1.0)
        for _ in range(10):
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = tuple(eye)
            client.camera.look_at = tuple(goal)
            settle(client, 1.0)
            if np.linalg.norm(np.asarray(client.camera.position) - eye) < 0.05:
                break
        print("ready", flush=True)
        rec = Recorder(app)
        for k in range(args.drags):
            v0 = app.session.state.version
            with rec.lock:
                rec.updates.clear()
            if not one_drag(page, client, app, 1.0 if k % 2 == 0 else -1.0):
                misses += 1
                print(f"drag {k + 1}: no grab", flush=True)
                continue
            if not _wait(lambda v0=v0: app.session.state.version > v0, 60):
                misses += 1
                print(f"drag {k + 1}: no commit", flush=True)
                continue
            version = app.session.state.version
            ok = _wait(
                lambda version=version: (
                    any(v >= version for _, v in rec.drawn) and app.session.wait(0)
                ),
                300,
            )
            with rec.lock:
                last = max(t for t, phase in rec.updates if phase == "update")
                t_draw = min(t for t, v in rec.drawn if v >= version) if ok else None
                t_iter = min((t for t, v in rec.iterations if v >= version), default=None)
                first_commit = min(
                    (t for t, v in rec.iterations if v > v0), default=None
                )  # a rested pose may have committed before the drag ended
            if t_draw is None:
                misses += 1
                continue
            frames = page.evaluate("() => window.__hgFrameTimes.slice(-400)")
            shown = min((f / 1000 for f in frames if f / 1000 > t_draw), default=None)
            if shown is None:
                time.sleep(1.0)
                frames = page.evaluate("() => window.__hgFrameTimes.slice(-400)")
                shown = min((f / 1000 for f in frames if f / 1000 > t_draw), default=t_draw)
            on_screen.append(shown - last)
            drawn_s.append(t_draw - last)
            session_s.append((t_iter or t_draw) - last)
            loads.append(load1())
            print(
                f"drag {k + 1}: on screen {shown - last:.2f} s, drawn {t_draw - last:.2f} s, "
                f"first committed iteration {((t_iter or t_draw) - last):.2f} s "
                f"(commits seen: {'rested' if first_commit and first_commit < last else 'end'}), "
                f"load {loads[-1]:.1f}",
                flush=True,
            )
            settle(client, 0.3)

    def pct(x, q):
        return float(np.percentile(x, q)) if x else float("nan")

    print(f"\n{args.scene}, robot {'hidden' if args.no_robot else 'shown'}, {machine()}")
    print(f"{len(on_screen)} drags measured, {misses} missed\n")
    print("| from the last pose update to | p50 s | p95 s | max s |")
    print("|---|---|---|---|")
    for name, xs in (
        ("committed plan on screen (browser frame)", on_screen),
        ("committed plan drawn by the app", drawn_s),
        ("first committed iteration done (session)", session_s),
    ):
        print(f"| {name} | {pct(xs, 50):.2f} | {pct(xs, 95):.2f} | {max(xs, default=0):.2f} |")
    lo, hi = min(loads, default=0), max(loads, default=0)
    print(f"\nload (1 min) during the drags: {lo:.1f}–{hi:.1f}")


if __name__ == "__main__":
    main()
