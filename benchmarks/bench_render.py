"""`hyperguider render` in headless Chromium (software WebGL): where the time goes, and the
report look against the app's look (what `render` drew before) in the same run.

For each scene: build the app and plan once per look (reported apart: that is planning, not
rendering), then time a one-shot render the old way (the app's look: shadows, environment
map, the robot's GLB meshes; the page painting on screen; a new browser per render) and the new
way (the report look, page out of view), and `--loop` more renders of the same app: the old way
pays for a browser and a page every time, the new way reuses one RenderContext and its page.
Wall seconds and the CPU seconds of the browser's processes (steadier than wall time on a
loaded machine) are printed for: page load + connect, first frame, every frame.

    python benchmarks/bench_render.py [--scenes stairs10 apartment] [--loop 3] [--size 1280x720]
        [--shots DIR]   # keep the PNGs

`apartment` is bench_voxelize.py's synthetic 9 x 9 x 2.3 m apartment (~40k triangles, 3 x 3
rooms with furniture), rendered from the top, cut above 1.2 m (the floor plan).
"""

from __future__ import annotations

import argparse
import datetime
import logging
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_voxelize import build_apartment  # noqa: E402

from hyperguider.app import OperatorApp, RenderContext, free_port, render_app  # noqa: E402
from hyperguider.pose import Pose  # noqa: E402
from hyperguider.scene import Scene, SceneMesh, load_scene  # noqa: E402


def _proc_stats() -> dict[int, tuple[int, float]]:
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                s = f.read()
        except OSError:
            continue
        rest = s[s.rindex(")") + 2 :].split()
        out[int(d)] = (int(rest[1]), (int(rest[11]) + int(rest[12])) / tick)
    return out


def browser_cpu() -> float:
    """CPU seconds of this process's descendants (Playwright's driver and Chromium): the
    living ones, plus those that exited and were waited for (a browser closed per render)."""
    t = os.times()
    info, me, total = _proc_stats(), os.getpid(), t.children_user + t.children_system
    for pid, (_, cpu) in info.items():
        p = pid
        while p in info and p not in (me, 1, 0):
            p = info[p][0]
        if p == me and pid != me:
            total += cpu
    return total


class Timer(logging.Handler):
    """Collects the render path's own log lines: page load and every get_render."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.page: list[float] = []
        self.frames: list[float] = []

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg.startswith("page loaded"):
            self.page.append(float(msg.split(" in ")[1].split()[0]))
        elif msg.startswith("get_render"):
            self.frames.append(float(msg.split(" took ")[1].split()[0]))


def apartment() -> Scene:
    parts = build_apartment()
    return Scene(
        name="apartment",
        description="bench_voxelize's synthetic apartment",
        path=None,
        voxel_size=0.05,
        robot="go1",
        start=Pose((1.5, 4.6, 0.28), 0.0),
        goal=Pose((7.5, 4.6, 0.28), 0.0),
        meshes=[SceneMesh(f"part{i:03d}", m, "concrete", True) for i, m in enumerate(parts)],
        cut_above=1.2,
    )


def scene_of(name: str):
    return apartment() if name == "apartment" else load_scene(name)


def run(name: str, look: str, loop: int, size: tuple[int, int], shots: Path | None) -> dict:
    scene = scene_of(name)
    view, cut = ("top", 1.2) if name == "apartment" else ("iso", None)
    tris = sum(len(m.mesh.faces) for m in scene.meshes)
    timer = Timer()
    log = logging.getLogger("hyperguider.app")
    log.addHandler(timer)
    log.setLevel(logging.INFO)
    tmp = Path(tempfile.mkdtemp(prefix="bench-render-"))
    t0 = time.perf_counter()
    app = OperatorApp(scene, port=free_port(), export_dir=tmp, look=look)
    try:
        assert app.wait_drawn(600)
        plan_s = time.perf_counter() - t0
        walls, cpus = [], []
        ctx = RenderContext() if look == "report" else None
        try:
            for k in range(1 + loop):
                out = (shots or tmp) / f"{name}-{look}-{k}.png"
                c0, w0 = browser_cpu(), time.perf_counter()
                if ctx is None:  # the old way: a browser and a page per render
                    render_app(app, out, width=size[0], height=size[1], view=view,
                               cut_above=cut)  # fmt: skip
                else:
                    render_app(app, out, width=size[0], height=size[1], view=view,
                               cut_above=cut, context=ctx)  # fmt: skip
                walls.append(time.perf_counter() - w0)
                cpus.append(browser_cpu() - c0)
                print(f"  {name} {look} render {k}: {walls[-1]:.1f} s wall, {cpus[-1]:.1f} s "
                      f"browser CPU, load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
        finally:
            if ctx is not None:
                ctx.close()
    finally:
        app.close()
        log.removeHandler(timer)
    return {
        "scene": name,
        "tris": tris,
        "look": look,
        "plan_s": plan_s,
        "walls": walls,
        "cpus": cpus,
        "page": timer.page,
        "frames": timer.frames,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["stairs10", "apartment"])
    ap.add_argument("--loop", type=int, default=3, help="renders after the first, same app")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--shots", type=Path, default=None)
    ap.add_argument("--looks", nargs="+", choices=("app", "report"), default=["app", "report"])
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    if args.shots:
        args.shots.mkdir(parents=True, exist_ok=True)
    print(f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, python "
          f"{platform.python_version()}, {datetime.date.today()}, load "
          f"{os.getloadavg()[0]:.1f}")  # fmt: skip
    print("| scene | look | app + plan | first render: wall / browser CPU | page load | "
          f"frames (s) | each of {args.loop} more: wall / CPU (median) |")
    print("|---|---|---|---|---|---|---|")
    for name in args.scenes:
        for look in args.looks:
            r = run(name, look, args.loop, size, args.shots)
            more_w = np.median(r["walls"][1:]) if args.loop else float("nan")
            more_c = np.median(r["cpus"][1:]) if args.loop else float("nan")
            frames = ", ".join(f"{f:.1f}" for f in r["frames"][:6])
            print(f"| {name} ({r['tris']:,} tris) | {look} | {r['plan_s']:.1f} s | "
                  f"{r['walls'][0]:.1f} s / {r['cpus'][0]:.1f} s | "
                  f"{', '.join(f'{p:.1f}' for p in r['page'][:2])} s | {frames} | "
                  f"{more_w:.1f} s / {more_c:.1f} s |", flush=True)  # fmt: skip
    print(f"load at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
