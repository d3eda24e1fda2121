"""`[[mesh]]` entries: a mesh file's chosen parts, checked and placed in the world frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from hyperguider.scene._parts import file_info, load_parts, select
from hyperguider.scene._placement import placement_matrix
from hyperguider.scene._schema import Context


def resolve_file(
    ctx: Context, path: str, name: str, base_dir: Path | None, what: str, *, folder: bool = False
) -> Path:
    """The entry's file as an existing absolute path (or folder, with `folder`: a ROS 2 bag),
    or a SceneError naming the key."""
    file = Path(name).expanduser()
    if not file.is_absolute():
        if base_dir is None:
            raise ctx.error(f"{path}.file", f"relative path {name!r} needs a scene file")
        file = base_dir / file
    if not (file.is_file() or (folder and file.is_dir())):
        raise ctx.error(f"{path}.file", f"no such {what} file: {file}")
    return file


def import_mesh(
    ctx: Context, path: str, e: dict, base_dir: Path | None
) -> tuple[trimesh.Trimesh, dict]:
    """Load a mesh file's parts (include/exclude), merge them and place the result (see
    _placement for the order). Returns the world-frame mesh and what scene-info reports."""
    file = resolve_file(ctx, path, e["file"], base_dir, "mesh")
    try:
        parts = load_parts(file)
    except Exception as exc:  # trimesh and pycollada raise many kinds for unreadable files
        raise ctx.error(f"{path}.file", f"cannot load mesh {file}: {exc}") from exc
    if not parts:
        raise ctx.error(f"{path}.file", f"mesh {file} has no triangles")
    kept, unused = select(parts, e["include"], e["exclude"])
    if unused:
        key = "include" if e["include"] and unused[0] in e["include"] else "exclude"
        shown = ", ".join(p.path for p in parts[:12]) + (", ..." if len(parts) > 12 else "")
        raise ctx.error(
            f"{path}.{key}", f"pattern {unused[0]!r} matches no part of {file.name} ({shown})"
        )
    if not kept:
        raise ctx.error(f"{path}.include", f"include/exclude leave no part of {file.name}")
    offsets = np.cumsum([0] + [len(p.vertices) for p in kept[:-1]])
    vertices = np.concatenate([p.vertices for p in kept]).reshape(-1, 3)
    faces = np.concatenate([p.faces + o for p, o in zip(kept, offsets, strict=True)])
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ctx.error(f"{path}.file", f"mesh {file} has faces that index missing vertices")
    if not np.isfinite(vertices).all(axis=1)[faces].all():
        raise ctx.error(f"{path}.file", f"mesh {file} has non-finite vertices")
    # Vertices are merged only where it matters: a filled mesh must be closed, which needs
    # shared vertices; the voxelizer, the collision BVH and footholds read triangles.
    mesh = trimesh.Trimesh(vertices, faces, process=bool(e["fill"]))
    mesh.update_faces(mesh.nondegenerate_faces())
    if len(mesh.faces) == 0 or not mesh.area > 0:
        raise ctx.error(f"{path}.file", f"mesh {file} is degenerate (zero area)")
    mesh.remove_unreferenced_vertices()
    mesh.apply_transform(placement_matrix(e))
    if e["fill"] and not mesh.is_watertight:
        raise ctx.error(
            f"{path}.fill",
            f"fill = true needs a closed (watertight) mesh, and {file.name} has open edges; "
            "set fill = false to voxelize only its surface",
        )
    declared = file_info(file)
    info = {
        "kind": "mesh",
        "file": str(file),
        "parts": [p.path for p in kept],
        "excluded": [p.path for p in parts if p not in kept],
        "declared_unit_m": declared.unit_m,
        "declared_up_axis": declared.up_axis,
        "up_axis": e["up_axis"],
        "scale": tuple(e["scale"]),
        "rpy_deg": tuple(e["rpy_deg"]),
    }
    return mesh, info


__all__ = ["import_mesh", "resolve_file"]
