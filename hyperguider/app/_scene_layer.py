"""The scene's geometry, one mesh per scene entry, coloured by its terrain class, with a
cutaway: geometry above a height is hidden or drawn faint, so a path inside a building shows.

The cut is made in the mesh data (trimesh's plane slice, capped where the mesh is closed), not
by a renderer clipping plane, so it looks the same in every browser, in `render` and in the
HTML export."""

from __future__ import annotations

import logging
import re
import threading

import numpy as np
import trimesh
import viser

log = logging.getLogger(__name__)

ROOT = "/scene"
GHOST_OPACITY = 0.15
"""Opacity of the part above the cut when it is drawn faint (the app's default)."""
SECTION_DARKEN = 0.55
"""The cut faces (walls seen in section) are drawn in the mesh's colour times this."""


def node_name(text: str) -> str:
    """A scene-tree-safe name: viser splits on '/', and odd characters make awkward URLs."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "item"


def cut_mesh(
    mesh: trimesh.Trimesh, z: float
) -> tuple[trimesh.Trimesh | None, trimesh.Trimesh | None, trimesh.Trimesh | None]:
    """(below, section, above) of `mesh` cut by the plane at height z: the part below, the cap
    faces that close it at z (None when the mesh is open and cannot be capped), the part above.
    A part that is empty is None."""
    zmin, zmax = float(mesh.bounds[0, 2]), float(mesh.bounds[1, 2])
    if zmax <= z:
        return mesh, None, None
    if zmin >= z:
        return None, None, mesh
    origin = (0.0, 0.0, float(z))
    try:
        below = mesh.slice_plane(origin, (0.0, 0.0, -1.0), cap=bool(mesh.is_watertight))
    except Exception:  # capping needs a closed section; an open mesh is cut without caps
        log.debug("capped cut failed for a mesh; cutting it open", exc_info=True)
        below = mesh.slice_plane(origin, (0.0, 0.0, -1.0))
    above = mesh.slice_plane(origin, (0.0, 0.0, 1.0))
    section = None
    if below is not None and len(below.faces):
        tri_z = below.vertices[below.faces][:, :, 2]
        flat = np.all(np.abs(tri_z - z) < 1e-6, axis=1) & (below.face_normals[:, 2] > 0.99)
        if flat.any() and mesh.is_watertight:
            section = trimesh.Trimesh(below.vertices, below.faces[flat], process=False)
            below = trimesh.Trimesh(below.vertices, below.faces[~flat], process=False)
    return (
        below if below is not None and len(below.faces) else None,
        section,
        above if above is not None and len(above.faces) else None,
    )


class SceneLayer:
    """Draws `scene.meshes` under /scene; redrawn when the session's scene or the cut changes.

    `draw` runs on the draw thread and `set_cut` on viser's callback pool: a lock keeps one
    redraw at a time."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.handles: list[viser.MeshHandle] = []
        self.cut_above: float | None = None
        """Height (m) above which geometry is cut away; None draws everything."""
        self.ghost_opacity = GHOST_OPACITY
        """Opacity of the cut-away part (0 hides it)."""
        self._scene = None
        self._lock = threading.RLock()
        self._slide = threading.Lock()
        self._slide_to: float | None = None
        """The newest slider value not drawn yet (see `slide_cut`)."""
        self._sliding = False

    def draw(self, scene, cut_above: float | None | str = "scene") -> None:
        """Draw `scene`; the cut is the scene file's `cut_above` unless one is given."""
        with self._lock:
            self._scene = scene
            if cut_above == "scene":
                cut_above = getattr(scene, "cut_above", None)
            self.cut_above = None if cut_above is None else float(cut_above)
            self._redraw()

    def set_cut(self, cut_above: float | None, ghost_opacity: float | None = None) -> None:
        """Move the cut (None: no cut) and redraw the scene's meshes."""
        with self._lock:
            self.cut_above = None if cut_above is None else float(cut_above)
            if ghost_opacity is not None:
                self.ghost_opacity = float(np.clip(ghost_opacity, 0.0, 1.0))
            if self._scene is not None:
                self._redraw()

    def slider_range(self) -> tuple[float, float, float]:
        """(min, max, value) for the app's "cut above" slider: the scene's height range, and
        the cut (at max: no cut)."""
        with self._lock:
            lo, hi = self._scene.bounds()[:, 2] if self._scene is not None else (0.0, 3.0)
            top = round(float(hi) + 0.05, 2)
            cut = self.cut_above
            return round(float(lo), 2), top, top if cut is None else min(round(cut, 2), top)

    def slide_cut(self, value) -> None:
        """The slider moved: cut there, or nowhere once it is at the top of the scene.

        A dragged slider sends a value per step, and one cut of a big mesh takes longer than
        a step: values that arrive while a redraw runs are coalesced, and the thread already
        drawing draws only the newest one next (a drag is then one or two redraws, and the
        last value always wins)."""
        v = float(value)
        if not np.isfinite(v):
            return
        with self._slide:
            self._slide_to = v
            if self._sliding:
                return
            self._sliding = True
        while True:
            with self._slide:
                v, self._slide_to = self._slide_to, None
                if v is None:
                    self._sliding = False
                    return
            try:
                with self._lock:
                    top = self.slider_range()[1]
                    cut = None if v >= top - 1e-6 else v
                    if cut != self.cut_above:
                        self.set_cut(cut)
            except BaseException:
                with self._slide:
                    self._sliding = False
                raise

    def _redraw(self) -> None:
        scene = self._scene
        self.clear()
        add = self.server.scene.add_mesh_simple
        for i, m in enumerate(scene.meshes):
            terrain = scene.terrains.get(m.terrain)
            color = tuple(int(c) for c in (terrain.color if terrain is not None else (160,) * 3))
            name = f"{ROOT}/{i:03d}_{node_name(m.name)}"
            below, section, above = (
                (m.mesh, None, None) if self.cut_above is None else cut_mesh(m.mesh, self.cut_above)
            )
            parts = [(name, below, color, 1.0)]
            dark = tuple(int(c * SECTION_DARKEN) for c in color)
            parts.append((f"{name}_section", section, dark, 1.0))
            if self.ghost_opacity > 0:
                parts.append((f"{name}_above", above, color, self.ghost_opacity))
            for node, mesh, rgb, opacity in parts:
                if mesh is None:
                    continue
                self.handles.append(
                    add(
                        node,
                        np.asarray(mesh.vertices, dtype=np.float32),
                        np.asarray(mesh.faces, dtype=np.uint32),
                        color=rgb,
                        opacity=None if opacity >= 1.0 else opacity,
                        flat_shading=True,
                        side="double",
                        cast_shadow=opacity >= 1.0,
                    )
                )

    def clear(self) -> None:
        with self._lock:
            for h in self.handles:
                h.remove()
            self.handles.clear()

    def legend(self, scene) -> str:
        """Markdown list of the terrain classes the scene uses, with their colours."""
        used = sorted({m.terrain for m in scene.meshes})
        items = []
        for name in used:
            t = scene.terrains[name]
            r, g, b = t.color
            items.append(
                f'<span style="display:inline-block;width:10px;height:10px;'
                f'background:rgb({r},{g},{b});margin-right:4px"></span>{name} (cost {t.cost:g})'
            )
        return '<div style="font-size:0.8em">' + "<br>".join(items) + "</div>"
