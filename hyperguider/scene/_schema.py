"""The scene file schema: every key a scene file may hold, declared once (type, default,
constraint), so that the loader, the error messages and docs/scenes.md agree.

`validate` turns raw TOML data into plain Python values or raises SceneError naming the file,
the key path (``stairs[0].rise``) and what is wrong; nothing below it ever sees an unknown key,
a wrong type or a non-finite number. How one value is checked is hyperguider.scene._fields'.
"""

from __future__ import annotations

from typing import Any

from hyperguider.scene._fields import (
    REQUIRED,
    SURVEY_MAGNITUDE,
    UP_AXES,
    Context,
    Field,
    validate_table,
)

_NAME_FIELD = Field("str", None, doc="mesh name shown in the UI; default `<section>[<i>]`")
_TERRAIN_FIELD = Field("str", "concrete", doc="terrain class name")

POSE = {
    "position": Field("vec3", doc="trunk position [x, y, z], metres"),
    "yaw_deg": Field("float", 0.0, doc="heading about world z, degrees (0 = +x)"),
}

GROUND = {
    "min": Field("vec2", doc="[x, y] of the ground's minimum corner, metres"),
    "max": Field("vec2", doc="[x, y] of the ground's maximum corner, metres"),
    "thickness": Field("float", 0.1, "length", doc="slab thickness below z = 0, metres"),
    "terrain": _TERRAIN_FIELD,
}

SCENE = {
    "name": Field("str", None, doc="scene name; default: the file's stem"),
    "description": Field("str", "", doc="one-line description"),
    "voxel_size": Field("float", 0.05, "length", doc="voxel edge for mapping, metres"),
    "robot": Field("str", "go1", doc="robot name"),
    "ground": Field("table", None, fields=GROUND, doc="optional ground slab, top at z = 0"),
    "start": Field("table", fields=POSE, doc="default start pose"),
    "goal": Field("table", fields=POSE, doc="default goal pose"),
    "cut_above": Field(
        "float", None, doc="views cut away geometry above this height (m): indoor scenes"
    ),
}

TERRAIN = {
    "cost": Field("float", None, "nonneg", doc="extra traversal cost (>= 0)"),
    "color": Field("color", None, doc="display colour [r, g, b] 0-255 or '#rrggbb'"),
}

_PLACEMENT = {
    "up_axis": Field("choice", "z", choices=UP_AXES, doc="the file axis that points up"),
    "scale": Field(
        "length_scale", (1.0, 1.0, 1.0), "positive", doc="unit name, scalar or [sx, sy, sz]"
    ),
    "rpy_deg": Field("vec3", (0.0, 0.0, 0.0), doc="roll, pitch, yaw about fixed x, y, z, deg"),
    "position": Field("vec3", (0.0, 0.0, 0.0), doc="translation, metres"),
}
"""How a file is put into the world, in this order: its own scene graph, up axis, scale,
rpy, position (see hyperguider.scene._placement)."""

MESH = {
    "file": Field("str", doc="mesh file, relative to the scene file"),
    "name": _NAME_FIELD,
    **_PLACEMENT,
    "include": Field("names", None, doc="glob patterns of node/geometry names to keep"),
    "exclude": Field("names", (), doc="glob patterns of node/geometry names to leave out"),
    "terrain": _TERRAIN_FIELD,
    "fill": Field("bool", False, doc="closed mesh: fill its inside when voxelizing"),
}

SCAN_REGION = {
    "min": Field("vec2", doc="[x, y] minimum corner, metres (world)"),
    "max": Field("vec2", doc="[x, y] maximum corner, metres (world)"),
    "z": Field("vec2", None, doc="[zmin, zmax]; absent: every height"),
    "terrain": Field("str", doc="terrain class of the voxels inside"),
}

SCAN = {
    "file": Field(
        "str",
        doc="point cloud: .ply, .xyz, .csv, .txt, .pts, .las, .laz, .e57, .pcd, .bt (OctoMap), "
        ".mcap, .db3 or a ROS 2 bag folder",
    ),
    "name": _NAME_FIELD,
    **_PLACEMENT,
    "position": Field(
        "vec3",
        (0.0, 0.0, 0.0),
        maximum=SURVEY_MAGNITUDE,
        doc="translation, metres (up to 1e8: from a survey's national grid to the scene)",
    ),
    "topic": Field("str", None, doc="ROS 2 bag / MCAP: PointCloud2 topic; default: the only one"),
    "time": Field(
        "vec2", None, "nonneg", doc="ROS 2 bag / MCAP: [from, to] s after the recording starts"
    ),
    "frame": Field(
        "str", None, doc="ROS 2 bag / MCAP: frame /tf carries the clouds into; default: tf root"
    ),
    "crop_z": Field("vec2", None, doc="[zmin, zmax] world heights to keep; absent: all"),
    "outlier_neighbors": Field(
        "int", 8, "nonneg", maximum=100, doc="k of the statistical outlier filter; 0: off"
    ),
    "outlier_std": Field("float", 2.0, "positive", doc="drop points this many sigmas out"),
    "min_points": Field("int", 1, "positive", maximum=10**6, doc="points for a voxel to count"),
    "point_radius": Field("float", 0.0, "nonneg", maximum=10.0, doc="horizontal splat, m"),
    "fill_holes": Field("bool", True, doc="fill voxels walled in by 3 of 4 side neighbours"),
    "snap_surfaces": Field(
        "bool", True, doc="a noisy floor in one voxel per column (no noise bumps)"
    ),
    "terrain": _TERRAIN_FIELD,
    "regions": Field("tables", [], fields=SCAN_REGION, doc="terrain by region"),
}

BOX = {
    "name": _NAME_FIELD,
    "center": Field("vec3", doc="box centre [x, y, z], metres"),
    "size": Field("scale", REQUIRED, "length", doc="[sx, sy, sz] or a scalar, metres"),
    "yaw_deg": Field("float", 0.0, doc="rotation about z, degrees"),
    "terrain": _TERRAIN_FIELD,
}

STAIRS = {
    "name": _NAME_FIELD,
    "origin": Field("vec3", doc="centre of the first step's front-bottom edge, metres"),
    "yaw_deg": Field("float", 0.0, doc="direction of ascent, degrees (0 = +x)"),
    "steps": Field("int", REQUIRED, "positive", maximum=1000, doc="number of steps"),
    "rise": Field("float", REQUIRED, "length", doc="height of one step, metres"),
    "tread": Field("float", REQUIRED, "length", doc="depth of one step, metres"),
    "width": Field("float", REQUIRED, "length", doc="width across the stairs, metres"),
    "landing": Field("float", 0.0, "nonneg", doc="extra top length past the last tread, m"),
    "terrain": _TERRAIN_FIELD,
}

RAMP = {
    "name": _NAME_FIELD,
    "start": Field("vec3", doc="centre of the low edge [x, y, z], metres"),
    "length": Field("float", REQUIRED, "length", doc="horizontal run, metres"),
    "width": Field("float", REQUIRED, "length", doc="width, metres"),
    "height": Field("float", REQUIRED, "length", doc="rise from low to high edge, metres"),
    "yaw_deg": Field("float", 0.0, doc="direction of ascent, degrees (0 = +x)"),
    "thickness": Field("float", None, "length", doc="slab thickness; absent: solid wedge"),
    "terrain": _TERRAIN_FIELD,
}

RUBBLE = {
    "name": _NAME_FIELD,
    "center": Field("vec3", doc="centre of the field; z is the level the blocks rest on"),
    "extent": Field("vec2", REQUIRED, "length", doc="[x, y] size of the field, metres"),
    "count": Field("int", REQUIRED, "positive", maximum=10000, doc="number of blocks"),
    "min_size": Field("scale", REQUIRED, "length", doc="smallest block edge(s), metres"),
    "max_size": Field("scale", REQUIRED, "length", doc="largest block edge(s), metres"),
    "seed": Field("int", 0, "nonneg", maximum=2**63 - 1, doc="random seed (numpy Generator)"),
    "terrain": _TERRAIN_FIELD,
}

GAP = {
    "name": _NAME_FIELD,
    "min": Field("vec2", doc="[x, y] minimum corner of the cut, metres"),
    "max": Field("vec2", doc="[x, y] maximum corner of the cut, metres"),
    "depth": Field("float", None, "length", doc="floor this far below z = 0; absent: a hole"),
    "terrain": Field("str", None, doc="terrain of the floor; default: the ground's"),
}

OPERATOR_BOX = {
    "name": Field("str", None, doc="label in reports"),
    "center": Field("vec3", doc="box centre [x, y, z], metres"),
    "size": Field("scale", REQUIRED, "length", doc="[sx, sy, sz] or a scalar, metres"),
    "yaw_deg": Field("float", 0.0, doc="rotation about z, degrees"),
}
"""A virtual obstacle the scripted operator of `hyperguider experiment guided` places; not
scene geometry (the planner sees it only when an experiment or the operator adds it)."""

TOP = {
    "scene": Field("table", fields=SCENE),
    "terrains": Field("map", {}, fields=TERRAIN),
    "mesh": Field("tables", [], fields=MESH),
    "scan": Field("tables", [], fields=SCAN),
    "box": Field("tables", [], fields=BOX),
    "stairs": Field("tables", [], fields=STAIRS),
    "ramp": Field("tables", [], fields=RAMP),
    "rubble": Field("tables", [], fields=RUBBLE),
    "gap": Field("tables", [], fields=GAP),
    "operator_box": Field("tables", [], fields=OPERATOR_BOX),
}
"""Every top-level key of a scene file."""


def validate(ctx: Context, data: Any) -> dict[str, Any]:
    """The whole scene file, checked against TOP: plain values with defaults filled in."""
    return validate_table(ctx, "", data, TOP)


__all__ = [
    "REQUIRED",
    "SURVEY_MAGNITUDE",
    "TOP",
    "UP_AXES",
    "Context",
    "Field",
    "validate",
]
