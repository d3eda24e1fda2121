"""Write the point clouds of the `*-scan` built-ins: each indoor scene's surfaces sampled as a
scanner would see them, with noise and stray points, deterministically (fixed seeds).

    python scenes/tools/make_scans.py    # rewrites scenes/meshes/{apartment,office}-scan.ply

Points are drawn uniformly over the scene's surfaces (FLOOR_DENSITY per m² on upward faces,
DENSITY on the others; faces below the floor, which no scanner sees, are left out), moved by
Gaussian noise of NOISE_M on each axis, and joined by STRAY_SHARE of stray points spread
uniformly through the room's box (dust, reflections, a passer-by). They are stored as a binary
PLY of int16 millimetres (6 bytes a point; the scan scenes read them with scale = "mm"), so
each file stays under 3 MB.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import trimesh

SCENES = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(SCENES.parent))
from hyperguider.scene import load_scene  # noqa: E402

DENSITY = 500.0
"""Points per m² of walls and sides: about 1.25 per 5 cm voxel face."""
FLOOR_DENSITY = 1500.0
"""Points per m² of upward-facing surfaces (floor, tops), as a scanner carried through the
rooms gives: about 3.75 per 5 cm voxel, so that few floor voxels get no point at all (at 1.5 a
voxel, one in five did, and each hole is a foothold that fails)."""
NOISE_M = 0.01
STRAY_SHARE = 0.005
SEEDS = {"apartment": 21, "office": 22}


def scan_points(scene_file: Path, seed: int) -> np.ndarray:
    """(n, 3) noisy points sampled from the scene's surfaces, plus stray points."""
    mesh = load_scene(scene_file).combined_mesh()
    keep = mesh.triangles_center[:, 2] > -0.02  # no scanner sees under the floor slab
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)
    rng = np.random.default_rng(seed)
    up = mesh.face_normals[:, 2] > 0.9
    parts = []
    for i, (faces, density) in enumerate(((up, FLOOR_DENSITY), (~up, DENSITY))):
        part = trimesh.Trimesh(mesh.vertices, mesh.faces[faces], process=False)
        pts, _ = trimesh.sample.sample_surface(part, int(part.area * density), seed=seed + i)
        parts.append(pts)
    pts = np.vstack(parts)
    pts = pts + rng.normal(0.0, NOISE_M, pts.shape)
    lo, hi = mesh.bounds
    stray = rng.uniform(lo, hi, (int(len(pts) * STRAY_SHARE), 3))
    return np.vstack([pts, stray])


def write_ply_mm(path: Path, pts: np.ndarray) -> None:
    """A binary little-endian PLY of int16 millimetre vertices."""
    mm = np.round(pts * 1000.0)
    if np.abs(mm).max() > 32767:
        raise ValueError(f"{path}: a coordinate is beyond ±32.767 m")
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(mm)}\nproperty short x\nproperty short y\nproperty short z\n"
        "end_header\n"
    )
    path.write_bytes(head.encode() + mm.astype("<i2").tobytes())


def main() -> int:
    for name, seed in SEEDS.items():
        pts = scan_points(SCENES / f"{name}.toml", seed)
        out = SCENES / "meshes" / f"{name}-scan.ply"
        out.parent.mkdir(exist_ok=True)
        write_ply_mm(out, pts)
        print(f"wrote {out}: {len(pts)} points, {out.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
