"""Voxelize a synthetic ~40k-triangle apartment (9 x 9 x 2.3 m) at 5 cm: ours vs trimesh.

Run:  PYTHONPATH=. python3 benchmarks/bench_voxelize.py [--quick] [--pitch 0.05]

Ours is timed on the whole apartment (median of repeats, after the numba kernel is compiled or
loaded from cache; that first call is reported separately). trimesh's `mesh.voxelized(pitch)`
runs on the whole apartment too (~100 s), or with --quick on one room only. Both run on the same
grid (trimesh centres voxels on multiples of the pitch, so our grid is shifted by half a voxel to
match), and the script checks that ours is a superset of trimesh's voxels: trimesh samples the
surface and is not conservative, so the fraction of our voxels it finds is reported too.
Prints machine info and a markdown table row.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time

import numpy as np
import trimesh

from hyperguider.mapping import GridSpec, voxelize
from hyperguider.mapping.voxels import _voxelize_kernel


def _box(center, extents, yaw=0.0) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=extents)
    m.apply_transform(trimesh.transformations.rotation_matrix(yaw, (0, 0, 1)))
    m.apply_translation(center)
    return m


def build_apartment(seed: int = 0) -> list[trimesh.Trimesh]:
    """The parts of a deterministic 9 x 9 x 2.3 m apartment (~40k triangles in all)."""
    rng = np.random.default_rng(seed)
    parts: list[trimesh.Trimesh] = []
    size, height, t = 9.0, 2.3, 0.15
    parts.append(_box((size / 2, size / 2, -0.05), (size, size, 0.1)))  # floor slab, top at 0
    for x, y, ex, ey in [
        (size / 2, t / 2, size, t),
        (size / 2, size - t / 2, size, t),
        (t / 2, size / 2, t, size),
        (size - t / 2, size / 2, t, size),
    ]:
        parts.append(_box((x, y, height / 2), (ex, ey, height)))
    # Interior walls on a 3 x 3 room layout, each with a 0.9 m door gap.
    for c in (3.0, 6.0):
        for s0 in (0.0, 3.0, 6.0):
            a, b = s0 + 0.4, s0 + 1.3  # door from a to b
            for lo, hi in ((s0, a), (b, s0 + 3.0)):
                mid, length = (lo + hi) / 2, hi - lo
                parts.append(_box((c, mid, height / 2), (t, length, height)))
                parts.append(_box((mid, c, height / 2), (length, t, height)))
    rooms = [(x0, y0) for x0 in (0.0, 3.0, 6.0) for y0 in (0.0, 3.0, 6.0)]
    for x0, y0 in rooms:
        # A table (top and four legs), turned at random.
        cx, cy = x0 + rng.uniform(1.0, 2.0), y0 + rng.uniform(1.0, 2.0)
        yaw = rng.uniform(0, np.pi)
        parts.append(_box((cx, cy, 0.74), (1.2, 0.7, 0.04), yaw))
        rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        for lx, ly in ((-0.55, -0.3), (-0.55, 0.3), (0.55, -0.3), (0.55, 0.3)):
            px, py = rot @ (lx, ly)
            parts.append(_box((cx + px, cy + py, 0.36), (0.05, 0.05, 0.72), yaw))
        # A few boxes (shelves, chests) and stools (cylinders), a ball or two.
        for _ in range(3):
            e = rng.uniform(0.2, 0.8, 3)
            parts.append(
                _box(
                    (x0 + rng.uniform(0.5, 2.5), y0 + rng.uniform(0.5, 2.5), e[2] / 2),
                    e,
                    rng.uniform(0, np.pi),
                )
            )
        for _ in range(3):
            cyl = trimesh.creation.cylinder(radius=rng.uniform(0.1, 0.25), height=0.45, sections=48)
            cyl.apply_translation((x0 + rng.uniform(0.4, 2.6), y0 + rng.uniform(0.4, 2.6), 0.225))
            parts.append(cyl)
        for _ in range(2):
            ball = trimesh.creation.icosphere(subdivisions=3, radius=rng.uniform(0.1, 0.3))
            ball.apply_translation(
                (x0 + rng.uniform(0.5, 2.5), y0 + rng.uniform(0.5, 2.5), rng.uniform(0.3, 1.8))
            )
            parts.append(ball)
    # A staircase of ten steps up to a landing, and a scanned-looking rubble patch.
    for s in range(10):
        h = 0.17 * (s + 1)
        parts.append(_box((5.7 + 0.28 * s + 0.14, 0.9, h / 2), (0.28, 1.0, h)))
    parts.append(_box((8.675, 1.5, 1.7 - 0.05), (0.35, 2.4, 0.1)))
    n = 60
    xs, ys = np.meshgrid(np.linspace(3.3, 5.7, n), np.linspace(3.3, 5.7, n), indexing="ij")
    zs = 0.05 + 0.08 * rng.random((n, n))
    verts = np.column_stack([xs.ravel(), ys.ravel(), zs.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate(
        [
            np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
            np.column_stack([a.ravel(), c.ravel(), d.ravel()]),
        ]
    )
    parts.append(trimesh.Trimesh(verts, faces, process=False))
    # A big subdivided dome lamp in the middle room, hanging from the ceiling height.
    dome = trimesh.creation.icosphere(subdivisions=4, radius=0.35)
    dome.apply_translation((4.5, 4.5, 1.9))
    parts.append(dome)
    return parts


def trimesh_grid_spec(mesh: trimesh.Trimesh, pitch: float) -> GridSpec:
    """Our grid with voxel centres on multiples of `pitch`, as trimesh's voxelized() uses."""
    lo = np.floor(mesh.bounds[0] / pitch) - 2
    hi = np.ceil(mesh.bounds[1] / pitch) + 2
    return GridSpec(tuple((lo - 0.5) * pitch), pitch, tuple((hi - lo + 1).astype(int)))


def compare_with_trimesh(mesh: trimesh.Trimesh, pitch: float) -> dict[str, float]:
    """Voxelize `mesh` with both on the same grid; time both and check ours ⊇ trimesh's."""
    spec = trimesh_grid_spec(mesh, pitch)
    t0 = time.perf_counter()
    ours = voxelize(mesh, pitch, spec=spec).occupied
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    theirs = mesh.voxelized(pitch)
    t_theirs = time.perf_counter() - t0
    idx = spec.world_to_index(theirs.points)
    inside = spec.contains(idx)
    idx = idx[inside]
    missing = int(np.count_nonzero(~ours[tuple(idx.T)])) + int(np.count_nonzero(~inside))
    return {
        "ours_s": t_ours,
        "trimesh_s": t_theirs,
        "ours_voxels": int(ours.sum()),
        "trimesh_voxels": len(theirs.points),
        "trimesh_not_in_ours": missing,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="trimesh on one room only")
    parser.add_argument("--pitch", type=float, default=0.05)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    print(f"date: {datetime.datetime.now().isoformat(timespec='seconds')}")
    print(
        f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, python {platform.python_version()}, trimesh {trimesh.__version__}"
    )

    parts = build_apartment()
    scene = trimesh.util.concatenate(parts)
    ext = scene.bounds[1] - scene.bounds[0]
    print(f"apartment: {len(scene.faces)} triangles, {ext[0]:.2f} x {ext[1]:.2f} x {ext[2]:.2f} m")

    t0 = time.perf_counter()
    voxelize(trimesh.creation.box(), 0.25)
    first = time.perf_counter() - t0
    stats = _voxelize_kernel.stats
    how = "loaded from numba cache" if sum(stats.cache_hits.values()) else "compiled"
    print(f"first call (kernel {how}): {first:.2f} s")

    times = []
    for _ in range(max(args.repeat, 1)):
        t0 = time.perf_counter()
        grid = voxelize(scene, args.pitch)
        times.append(time.perf_counter() - t0)
    t_full = statistics.median(times)
    print(
        f"ours, whole apartment: median {t_full:.3f} s of {len(times)} "
        f"(grid {grid.spec.shape}, {int(grid.occupied.sum())} voxels)"
    )

    if args.quick:
        room = trimesh.util.concatenate([p for p in parts if np.all(p.bounds[1][:2] <= 3.1)])
        subject, label = room, f"room subset ({len(room.faces)} tris)"
    else:
        subject, label = scene, f"apartment ({len(scene.faces)} tris)"
    r = compare_with_trimesh(subject, args.pitch)
    superset = r["trimesh_not_in_ours"] == 0
    print(
        f"trimesh voxels not in ours: {r['trimesh_not_in_ours']} "
        f"({'ours is a superset' if superset else 'NOT a superset'}); trimesh finds "
        f"{r['trimesh_voxels'] / r['ours_voxels']:.1%} of our {r['ours_voxels']} voxels"
    )
    print()
    print("| scene | pitch | ours (s) | trimesh voxelized (s) | trimesh / ours | superset |")
    print("|---|---|---|---|---|---|")
    print(
        f"| {label} | {args.pitch} | {r['ours_s']:.3f} | {r['trimesh_s']:.1f} | "
        f"{r['trimesh_s'] / r['ours_s']:.0f}x | {'yes' if superset else 'no'} |"
    )
    if not superset:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
