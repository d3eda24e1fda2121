"""What the bridge sends: session state turned into protocol frames (docs/xr-protocol.md).

Pure functions of a Session's immutable `model` and one `snapshot()`, so every frame describes
one edit state and carries its version; the server only decides when to send them. Nothing
here reads the planner's mutable world (`Session.world`): it runs on worker threads.
"""

from __future__ import annotations

import msgspec
import numpy as np

from ..mapping import ACTIONS
from ..view import STOPS, colormap, foothold_points, robot_meshes, surface_cells, voxel_colors
from . import messages, protocol

MAX_VOXELS = 200_000
"""Scene voxels beyond this are thinned evenly (the client draws them instanced)."""


def _vec3(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _pose(p) -> messages.PoseView:
    return messages.PoseView(_vec3(p.position), float(p.yaw))


def scene_frame(session) -> bytes:
    """Scene meshes, terrain legend, the voxel map's surface cells and the robot's body meshes:
    all from the immutable model, so one frame serves the whole session (the standable cells,
    which the boxes change, go in `standable_frame`)."""
    scene, model = session.scene, session.model
    spec = model.spec
    arrays: dict[str, np.ndarray] = {}
    meshes = []
    for i, m in enumerate(scene.meshes):
        terrain = scene.terrains.get(m.terrain)
        color = terrain.color if terrain is not None else (160, 160, 160)
        arrays[f"mesh{i}_vertices"] = np.asarray(m.mesh.vertices, np.float32)
        arrays[f"mesh{i}_faces"] = np.asarray(m.mesh.faces, np.uint32)
        meshes.append({"name": m.name, "terrain": m.terrain, "color": [int(c) for c in color]})
    cells = surface_cells(model.grid.occupied)
    if len(cells) > MAX_VOXELS:
        cells = cells[np.linspace(0, len(cells) - 1, MAX_VOXELS).astype(np.int64)]
    arrays["voxels"] = spec.index_to_world(cells).astype(np.float32).reshape(-1, 3)
    arrays["voxel_colors"] = voxel_colors(scene, model.grid.terrain, cells)
    rm = robot_meshes(session.robot)
    bodies = []
    for k, (v, f, color) in enumerate(rm.meshes):
        arrays[f"body{k}_vertices"] = v
        arrays[f"body{k}_faces"] = f
        bodies.append({"name": rm.bodies[k], "color": list(color)})
    used = sorted({m.terrain for m in scene.meshes})
    legend = [
        {"name": n, "color": list(scene.terrains[n].color), "cost": scene.terrains[n].cost}
        for n in used
        if n in scene.terrains
    ]
    lo, hi = scene.bounds()
    return protocol.binary(
        "scene",
        arrays,
        version=session.state.version,
        protocol=protocol.PROTOCOL,
        name=scene.name,
        robot=session.robot.name,
        voxel_size=float(spec.voxel_size),
        standing_height=float(session.robot.standing_height),
        bounds=[[float(v) for v in lo], [float(v) for v in hi]],
        meshes=meshes,
        bodies=bodies,
        terrains=legend,
        colormap=[[int(c) for c in row] for row in STOPS],
    )


def standable_frame(session, snap) -> bytes:
    """The standable cells the snapshot carries (the planner's immutable copy, boxes included):
    `version` is the edit state whose obstacles they hold, `world_version` the maps' own."""
    spec = session.model.spec
    standable = snap.standable
    cells = np.argwhere(standable.cells) if standable is not None else np.zeros((0, 3), np.int64)
    return protocol.binary(
        "standable",
        {"points": spec.index_to_world(cells).astype(np.float32).reshape(-1, 3)},
        version=int(standable.version if standable is not None else snap.state.version),
        world_version=int(standable.world_version if standable is not None else 0),
    )


def state_message(state) -> str:
    """Start, goal, obstacle boxes and waypoints of one edit state (a text frame)."""
    return messages.encode(
        messages.StateUpdate(
            version=state.version,
            start=_pose(state.start),
            goal=_pose(state.goal),
            obstacles=[
                messages.ObstacleView(oid, _vec3(box.center), _vec3(box.size), float(box.yaw))
                for oid, box in state.obstacles
            ],
            waypoints=[messages.WaypointView(wid, _vec3(p.position)) for wid, p in state.waypoints],
        )
    )


def _row(stats) -> messages.IterationRow | None:
    if stats is None:
        return None
    return messages.IterationRow(
        index=int(stats.index),
        time_s=float(stats.time_s),
        states=int(stats.path_states),
        requests=int(stats.requests),
        length_m=float(stats.path_length_m),
        reached_goal=bool(stats.reached_goal),
        partial_reason=str(stats.partial_reason),
        stop_reason=stats.stop_reason,
    )


def status_message(snap, progress: tuple[int, int, int] | None = None) -> str:
    """Planner status and the latest iteration's row (time, states, requests)."""
    row = snap.result.stats if snap.result is not None else None
    if row is None and snap.history:
        row = snap.history[-1]
    prog = None
    if progress is not None and progress[0] == snap.state.version:
        prog = messages.LocalCounts(states=progress[1], requests=progress[2])
    return messages.encode(
        messages.StatusUpdate(
            version=snap.state.version,
            status=snap.status,
            detail=snap.detail,
            row=_row(row),
            progress=prog,
            iterations=len(snap.history),
        )
    )


def preview_frame(version: int, points: np.ndarray, request: int) -> bytes:
    """A global plan of the run in progress (GlobalPathReady), before the local planner ends."""
    return protocol.binary(
        "global_path",
        {"points": np.asarray(points, np.float32).reshape(-1, 3)},
        version=int(version),
        request=int(request),
    )


def result_frame(session, result) -> bytes:
    """One completed iteration: global path, local trunk path, body poses per state, footholds."""
    spec = session.model.spec
    cells = result.global_cells()
    cells = cells if cells is not None else np.zeros((0, 3), np.int64)
    gpts = spec.index_to_world(cells) if len(cells) else np.zeros((0, 3))
    states = result.states
    trunk = np.array([s.position for s in states], float) if states else np.zeros((0, 3))
    feet, legs = foothold_points(states)
    rm = robot_meshes(session.robot)
    return protocol.binary(
        "result",
        {
            "global": gpts.astype(np.float32).reshape(-1, 3),
            "trunk": trunk.astype(np.float32).reshape(-1, 3),
            "poses": rm.poses(states),
            "footholds": np.asarray(feet, np.float32).reshape(-1, 3),
            "foothold_legs": np.asarray(legs, np.uint8),
        },
        version=int(result.version),
        row=msgspec.to_builtins(_row(result.stats)),
    )


def weights_frame(session, snap) -> bytes:
    """The positional weight heatmap (cell centres, values, colours) and the action weights."""
    spec = session.model.spec
    keys, values = snap.position_weights
    keys = np.asarray(keys, np.int64).reshape(-1, 3)
    values = np.asarray(values, float).reshape(-1)
    ok = np.isfinite(values)
    keys, values = keys[ok], values[ok]
    lo, hi = (float(values.min()), float(values.max())) if len(values) else (0.0, 0.0)
    akeys, avalues = snap.action_weights
    akeys = np.asarray(akeys, np.int64).reshape(-1, 4)
    avalues = np.asarray(avalues, float).reshape(-1)
    aok = np.isfinite(avalues) & (akeys[:, 3] >= 0) & (akeys[:, 3] < len(ACTIONS))
    akeys, avalues = akeys[aok], avalues[aok]
    a = spec.index_to_world(akeys[:, :3]) if len(akeys) else np.zeros((0, 3))
    b = spec.index_to_world(akeys[:, :3] + ACTIONS[akeys[:, 3]]) if len(akeys) else a
    alo, ahi = (float(avalues.min()), float(avalues.max())) if len(avalues) else (0.0, 0.0)
    return protocol.binary(
        "weights",
        {
            "centers": spec.index_to_world(keys).astype(np.float32).reshape(-1, 3),
            "values": values.astype(np.float32),
            "colors": colormap(values, lo, hi).reshape(-1, 3),
            "action_segments": np.stack([a, a + 0.8 * (b - a)], axis=1).astype(np.float32),
            "action_colors": colormap(avalues, alo, ahi).reshape(-1, 3),
        },
        version=int(snap.state.version),
        range=[lo, hi],
        action_range=[alo, ahi],
    )
