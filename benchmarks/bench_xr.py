"""The XR client's budget in headless Chromium (software WebGL) with an iwer-emulated Quest 3:
three.js renderer.info draw calls and triangles and the frame time, flat and immersive, with
every layer on; and the latency from an XR edit (a move_obstacle message from the page) to the
new global path arriving in the page, beside the desktop's figure (Session edit → GlobalPathReady
event) measured on the same session in the same run.

    python benchmarks/bench_xr.py [--scenes stairs10 cluttered] [--voxel-size 0.05] [--edits 50]
        [--shots DIR]   # also write table-top and walk-in screenshots (docs/img)

Needs a Chromium (as hyperguider.browser finds one) and web/node_modules (`cd web && npm ci`;
done for you when missing).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _xr_page import frames, open_xr, wait_js  # noqa: E402

from hyperguider.app import free_port  # noqa: E402
from hyperguider.app._export import CHROMIUM_ARGS  # noqa: E402
from hyperguider.browser import render_ready  # noqa: E402
from hyperguider.session import GlobalPathReady, Session  # noqa: E402
from hyperguider.xr import XRBridge  # noqa: E402

ALL_ON = """() => { for (const b of __hgxr.app.panel.buttons) {
  if (b.key.startsWith('layer-') && !b.active()) b.action(); } }"""
SAMPLE = """async (ms) => {
  const t0 = performance.now(); const d = [];
  const s = __hgxr.app.renderer.xr.getSession();
  await new Promise((ok) => {
    let last = performance.now();
    const f = () => { const now = performance.now(); d.push(now - last); last = now;
      if (now - t0 > ms) ok(); else (s ? s.requestAnimationFrame(f) : requestAnimationFrame(f)); };
    s ? s.requestAnimationFrame(f) : requestAnimationFrame(f);
  });
  d.shift(); d.sort((a, b) => a - b);
  return { median: d[Math.floor(d.length / 2)], n: d.length, info: __hgxr.info };
}"""
DEFAULT_LAYERS = """() => { for (const b of __hgxr.app.panel.buttons) {
  const off = b.key === 'layer-voxels' || b.key === 'layer-standable';
  if (b.key.startsWith('layer-') && b.active() === off) b.action(); } }"""
EDIT = """async ([oid, c]) => {
  const v0 = __hgxr.version; const t0 = performance.now();
  __hgxr.send('move_obstacle', { obstacle: oid, center: c, yaw: 0 });
  for (;;) {
    const e = __hgxr.log.find((l) => l[0] === 'global_path' && l[1] > v0 && l[2] >= t0);
    if (e) return e[2] - t0;
    if (performance.now() - t0 > 20000) return -1;
    await new Promise((ok) => setTimeout(ok, 1));
  }
}"""


def measure(browser, scene: str, voxel: float, edits: int, shots: Path | None) -> dict:
    session = Session(scene, voxel_size=voxel)
    assert session.wait(300)
    mid = (np.asarray(session.state.start.position) + np.asarray(session.state.goal.position)) / 2
    oid = session.add_obstacle([mid[0], mid[1] + 0.3, mid[2]], [0.3, 0.3, 0.3])
    assert session.wait(300)
    bridge = XRBridge(lambda: session, port=free_port())
    out: dict = {"scene": scene}
    try:
        page = open_xr(browser, bridge.url, width=800, height=450)
        v = session.state.version
        wait_js(page, f"__hgxr.resultVersion === {v}", timeout=300)
        page.evaluate(ALL_ON)
        out["flat"] = page.evaluate(SAMPLE, 3000)
        page.evaluate("() => { __hgxr.enterVR(); }")
        wait_js(page, "__hgxr.presenting", timeout=60)
        page.evaluate("() => __iwer.quaternion.set(-0.38, 0, 0, 0.92)")
        frames(page, 3)
        out["table"] = page.evaluate(SAMPLE, 3000)
        page.evaluate("() => { __hgxr.setView('walk'); __iwer.quaternion.set(-0.2, 0, 0, 0.98); }")
        frames(page, 3)
        out["walk"] = page.evaluate(SAMPLE, 3000)
        if shots:  # with the layers the page starts with (voxels and standable cells off)
            page.evaluate(DEFAULT_LAYERS)
            page.evaluate("() => __hgxr.setView('table')")
            page.evaluate("() => __iwer.quaternion.set(-0.38, 0, 0, 0.92)")
            frames(page, 3)
            page.screenshot(path=str(shots / f"xr-table-{scene}.png"))
            page.evaluate("() => __hgxr.setView('walk')")
            page.evaluate("() => __iwer.quaternion.set(-0.2, 0, 0, 0.98)")
            frames(page, 3)
            page.screenshot(path=str(shots / f"xr-walk-{scene}.png"))
        page.evaluate("() => __hgxr.setView('table')")
        # Latency with the render loop paused: a software-rendered frame takes 0.4-2.5 s here and
        # a message waits for the frame in progress; a headset GPU renders one in 11-14 ms.
        page.evaluate("() => __hgxr.app.renderer.setAnimationLoop(null)")

        rng = np.random.default_rng(0)
        xr_lat = []
        for _ in range(edits):
            c = [
                float(mid[0] + rng.uniform(-0.8, 0.8)),
                float(mid[1] + rng.uniform(-0.5, 0.5)),
                float(mid[2]),
            ]
            ms = page.evaluate(EDIT, [oid, c])
            if ms < 0:
                raise SystemExit("no global path in the page within 20 s")
            xr_lat.append(ms)  # no wait for the local planner: the next edit cancels it
        out["xr_ms"] = np.array(xr_lat)

        seen, target = threading.Event(), {"v": -1}
        session.subscribe(
            lambda e: (
                seen.set()
                if isinstance(e, GlobalPathReady) and e.version == target["v"] and e.request == 1
                else None
            )
        )
        desk = []
        for _ in range(edits):
            c = [mid[0] + rng.uniform(-0.8, 0.8), mid[1] + rng.uniform(-0.5, 0.5), mid[2]]
            seen.clear()
            t0 = time.perf_counter()
            session.move_obstacle(oid, c)
            target["v"] = session.state.version
            if not seen.wait(20):
                raise SystemExit("no global path event within 20 s")
            desk.append((time.perf_counter() - t0) * 1000)
        out["desk_ms"] = np.array(desk)
        page.close()
    finally:
        bridge.close()
        session.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scenes", nargs="+", default=["stairs10", "cluttered"])
    ap.add_argument("--voxel-size", type=float, default=0.05)
    ap.add_argument("--edits", type=int, default=50)
    ap.add_argument("--shots", type=Path, default=None)
    args = ap.parse_args()
    if args.shots:
        args.shots.mkdir(parents=True, exist_ok=True)
    from playwright.sync_api import sync_playwright

    exe = render_ready()
    rows = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        for scene in args.scenes:
            rows.append(measure(browser, scene, args.voxel_size, args.edits, args.shots))
            r = rows[-1]
            print(scene, {k: r[k] for k in ("flat", "table", "walk")}, flush=True)
            print(scene, "xr ms", np.round(r["xr_ms"], 1).tolist(), flush=True)
            print(scene, "desk ms", np.round(r["desk_ms"], 1).tolist(), flush=True)
        browser.close()
    print(f"# bench_xr  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}")
    print("| scene @ voxel | view | draw calls | triangles | points | frame time ms (median) |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        for view in ("flat", "table", "walk"):
            s = r[view]
            i = s["info"]
            print(
                f"| {r['scene']} @ {args.voxel_size} m | {view} | {i['calls']} | "
                f"{i['triangles']} | {i['points']} | {s['median']:.1f} |"
            )
    print()
    print(
        "| scene @ voxel | edits | XR edit → global path in the page p50 ms | p95 ms "
        "| desktop (Session edit → GlobalPathReady) p50 ms | p95 ms |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        x, d = r["xr_ms"], r["desk_ms"]
        print(
            f"| {r['scene']} @ {args.voxel_size} m | {len(x)} | {np.percentile(x, 50):.1f} | "
            f"{np.percentile(x, 95):.1f} | {np.percentile(d, 50):.1f} | "
            f"{np.percentile(d, 95):.1f} |"
        )


if __name__ == "__main__":
    main()
