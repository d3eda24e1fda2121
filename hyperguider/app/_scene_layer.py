"""The scene's geometry, one mesh per scene entry, coloured by its terrain class."""

from __future__ import annotations

import re

import numpy as np
import viser

ROOT = "/scene"


def node_name(text: str) -> str:
    """A scene-tree-safe name: viser splits on '/', and odd characters make awkward URLs."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "item"


class SceneLayer:
    """Draws `scene.meshes` under /scene; redrawn only when the session's scene changes."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.handles: list[viser.MeshHandle] = []

    def draw(self, scene) -> None:
        self.clear()
        for i, m in enumerate(scene.meshes):
            terrain = scene.terrains.get(m.terrain)
            color = terrain.color if terrain is not None else (160, 160, 160)
            self.handles.append(
                self.server.scene.add_mesh_simple(
                    f"{ROOT}/{i:03d}_{node_name(m.name)}",
                    np.asarray(m.mesh.vertices, dtype=np.float32),
                    np.asarray(m.mesh.faces, dtype=np.uint32),
                    color=tuple(int(c) for c in color),
                    flat_shading=True,
                    side="double",
                )
            )

    def clear(self) -> None:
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
