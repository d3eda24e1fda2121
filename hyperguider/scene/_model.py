"""What a loaded scene is: world-frame meshes labelled with terrain classes, plus the defaults
(voxel size, robot, start and goal) the session starts from."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from hyperguider.errors import SceneError
from hyperguider.pose import Pose


@dataclass(frozen=True)
class Terrain:
    """A terrain class: how much walking on it costs and how it is drawn."""

    name: str
    """Class name used by scene entries (`terrain = "mud"`)."""
    cost: float
    """Extra traversal cost, >= 0 (0 = as easy as concrete); the planner decides the units."""
    color: tuple[int, int, int]
    """Display colour, RGB 0-255."""

    def __post_init__(self) -> None:
        cost = float(self.cost)
        if not (math.isfinite(cost) and cost >= 0):
            raise SceneError(
                f"terrain {self.name!r}: cost must be a finite number >= 0, got {cost}"
            )
        color = tuple(int(c) for c in self.color)
        if len(color) != 3 or not all(0 <= c <= 255 for c in color):
            raise SceneError(f"terrain {self.name!r}: color must be 3 ints in 0-255, got {color}")
        object.__setattr__(self, "cost", cost)
        object.__setattr__(self, "color", color)


DEFAULT_TERRAINS: dict[str, Terrain] = {
    t.name: t
    for t in (
        Terrain("concrete", 0.0, (165, 165, 160)),
        Terrain("gravel", 0.5, (135, 125, 110)),
        Terrain("grass", 0.3, (95, 165, 70)),
        Terrain("mud", 1.5, (115, 85, 55)),
        Terrain("ice", 2.0, (185, 225, 245)),
        Terrain("wood", 0.1, (175, 125, 75)),
    )
}
"""The built-in terrain classes, in the order that gives them their ids (0..5)."""


@dataclass
class SceneMesh:
    """One piece of scene geometry in the world frame (z up, metres) with its terrain class."""

    name: str
    """Unique within the scene: the entry's `name`, or `<section>[<index>]` such as `box[2]`."""
    mesh: trimesh.Trimesh
    """Triangles in world coordinates."""
    terrain: str
    """Key into Scene.terrains."""
    fill: bool
    """True for closed solids whose inside is occupied too (voxelize filled), False for
    surfaces or open meshes (voxelize the surface only)."""
    info: dict = field(default_factory=dict)
    """What the import of a file did, for scene-info: file, parts kept and left out, points
    read and dropped, the file's declared unit and up axis. Empty for primitives."""


@dataclass(frozen=True)
class OperatorBox:
    """A virtual obstacle box a scene file scripts for the guided experiment."""

    name: str
    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    """Radians about world z."""


@dataclass
class Scene:
    """A loaded scene: geometry, terrain classes and the defaults a session starts with."""

    name: str
    """Scene name (a built-in's name is its file stem)."""
    description: str
    """One line for lists and titles."""
    path: Path | None
    """The TOML file it came from; None for scenes built from a dict."""
    voxel_size: float
    """Voxel edge for mapping, metres."""
    robot: str
    """Robot name the scene is sized for (e.g. "go1")."""
    start: Pose
    """Default start pose of the trunk."""
    goal: Pose
    """Default goal pose of the trunk."""
    meshes: list[SceneMesh] = field(default_factory=list)
    """All geometry, world frame."""
    terrains: dict[str, Terrain] = field(default_factory=lambda: dict(DEFAULT_TERRAINS))
    """Terrain classes by name; insertion order defines terrain ids (see terrain_names)."""
    operator_boxes: list[OperatorBox] = field(default_factory=list)
    """The scripted operator's virtual obstacles for guided experiments (`[[operator_box]]`)."""
    cut_above: float | None = None
    """Views cut away geometry above this height (m), so a path indoors shows; None: no cut."""
    warnings: list[str] = field(default_factory=list)
    """What looked wrong at load (upside down, start or goal over no geometry): `plan`,
    `serve` and `scene-info` print these; the scene is usable anyway."""

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds of all geometry, [[xmin, ymin, zmin], [xmax, ymax, zmax]]."""
        if not self.meshes:
            raise SceneError(f"scene {self.name!r} has no geometry")
        b = np.array([m.mesh.bounds for m in self.meshes], dtype=float)
        return np.array([b[:, 0].min(axis=0), b[:, 1].max(axis=0)])

    def combined_mesh(self) -> trimesh.Trimesh:
        """All meshes as one Trimesh (for drawing, ray casts and export)."""
        if not self.meshes:
            raise SceneError(f"scene {self.name!r} has no geometry")
        return trimesh.util.concatenate([m.mesh for m in self.meshes])

    def terrain_names(self) -> list[str]:
        """Terrain names in id order: the defaults first (concrete, gravel, grass, mud, ice,
        wood), then the scene's own classes in file order. Id i = terrain_names()[i]."""
        return list(self.terrains)
