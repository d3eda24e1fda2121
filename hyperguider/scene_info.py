"""What a user should know about a scene before planning on it (`hyperguider scene-info`):
its size, what was imported and how, which way is up, where the robot can stand, and
whether start and goal are connected. Plus `load_warnings`, the part `plan` and `serve`
print when they load a scene.

Core code: it builds the same maps a session plans on (hyperguider.planning.world) and
reports in metres; the CLI only prints `SceneReport.text()`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidPoseError
from .planning.components import Components, components, where
from .planning.global_planner import snap_to_standable
from .planning.passability import REACH, BodyNeeds, Passage, robot_needs
from .planning.separation import Separation, separation
from .scene import Scene, UpEvidence, units_guess, up_axis_guess, up_evidence

LEVEL_SHARE = 0.05
"""A height with at least this share of the standable floor (and 0.5 m²) is a level; the
rest is stairs, ramps and slopes in between."""


@dataclass
class Level:
    """Standable floor at one height."""

    floor_z: float
    """Height of the floor (the centre of the occupied voxel under the trunk), m."""
    area: float
    """m² of floor where the robot can stand at that height."""


@dataclass
class SceneReport:
    """Everything scene-info prints, as data (tests read the fields, users the text)."""

    scene: Scene
    bounds: np.ndarray
    triangles: int
    points: int
    evidence: UpEvidence
    units: str
    robot: str = ""
    voxel_size: float = 0.0
    levels: list[Level] = field(default_factory=list)
    between_area: float = 0.0
    """m² of standable floor on no level (stairs, ramps)."""
    region_areas: list[float] = field(default_factory=list)
    """m² of each connected standable region, largest first."""
    start_region: int = 0
    """Rank (1 = largest) of the region the start stands in; 0: it stands nowhere."""
    goal_region: int = 0
    needs: BodyNeeds | None = None
    """What the robot needs of the free space (with a robot)."""
    passages: list[Passage] = field(default_factory=list)
    """The narrowest places along the global start→goal path, narrowest first."""
    separation: Separation | None = None
    """What separates start and goal when no path joins them."""
    warnings: list[str] = field(default_factory=list)

    @property
    def same_region(self) -> bool:
        return self.start_region > 0 and self.start_region == self.goal_region

    def text(self) -> str:
        """The report as printed by `hyperguider scene-info`."""
        s, b = self.scene, self.bounds
        size = b[1] - b[0]
        out = [f"scene {s.name}" + (f"  ({s.path})" if s.path else "")]
        out.append(
            f"bounds  x {b[0, 0]:.2f}..{b[1, 0]:.2f}  y {b[0, 1]:.2f}..{b[1, 1]:.2f}  "
            f"z {b[0, 2]:.2f}..{b[1, 2]:.2f} m  ({size[0]:.2f} x {size[1]:.2f} x {size[2]:.2f} m)"
        )
        out.append(f"geometry  {len(s.meshes)} meshes, {self.triangles:,} triangles")
        for m in s.meshes:
            out.extend(f"  {line}" for line in _import_lines(m))
        out.append(f"units  {self.units}")
        ev = self.evidence
        out.append(
            f"up axis  {100 * ev.up_share:.0f}% of the horizontal area faces up "
            f"({ev.up_area:.1f} m² up, {ev.down_area:.1f} m² down); floor found at z "
            f"{ev.floor_z:.2f} m ({ev.floor_area:.1f} m² facing up there); the geometry rises "
            f"{ev.above:.2f} m above it and hangs {ev.below:.2f} m below"
        )
        if self.robot:
            out.append(f"standable  (robot {self.robot}, voxel {self.voxel_size:g} m)")
            for lv in self.levels:
                out.append(f"  level with floor at z {lv.floor_z:.2f} m: {lv.area:.2f} m²")
            if self.between_area > 0:
                out.append(f"  between levels (stairs, ramps, slopes): {self.between_area:.2f} m²")
            areas = ", ".join(f"{a:.2f}" for a in self.region_areas[:6])
            more = ", ..." if len(self.region_areas) > 6 else ""
            out.append(f"  connected regions: {len(self.region_areas)} ({areas}{more} m²)")
            for name, rank in (("start", self.start_region), ("goal", self.goal_region)):
                pose = getattr(s, name).xyz
                spot = f"({pose[0]:.2f}, {pose[1]:.2f}, {pose[2]:.2f}) m"
                if rank:
                    area = self.region_areas[rank - 1]
                    out.append(f"  {name} {spot} stands in region {rank} ({area:.2f} m²)")
                else:
                    out.append(f"  {name} {spot} stands in no region")
            verdict = "yes" if self.same_region else "NO"
            out.append(f"  start and goal in the same region: {verdict}")
            out.extend(self._passability_lines())
        out.append("warnings" if self.warnings else "warnings  none")
        out.extend(f"  - {w}" for w in self.warnings)
        return "\n".join(out)


    def _passability_lines(self) -> list[str]:
        if self.needs is None:
            return []
        out = [f"passability  ({self.needs.text()})"]
        if self.separation is not None:
            out.append(f"  what separates start and goal: {self.separation.text}")
        elif self.passages:
            out.append("  narrowest places along the start→goal path:")
            out.extend(f"  {n}. {p.text(self.needs)}" for n, p in enumerate(self.passages, 1))
        elif self.same_region:
            out.append(f"  the start→goal path is open for {REACH:g} m on both sides")
        return out


def _import_lines(m) -> list[str]:
    info = m.info
    if not info:
        return []
    name = f"{m.name}: {len(m.mesh.faces):,} triangles"
    if info.get("kind") == "scan":
        lines = [
            f"{name} from {info['points']:,} points of {info['file']}: "
            f"{info.get('cropped', 0):,} cropped, {info['outliers']:,} outliers dropped, "
            f"{info['voxels']:,} voxels occupied ({info['sparse_voxels']:,} too sparse, "
            f"{info['filled']:,} holes filled), "
            f"{info['terrain_voxels']:,} of them {m.terrain}"
        ]
        if info.get("source"):
            lines.append(f"  {info['source']}")
        return lines + _guess_lines(m)
    lines_guess = _guess_lines(m)
    kept, left = info["parts"], info["excluded"]
    lines = [
        f"{name} from {info['file']} (up_axis {info['up_axis']!r}, scale {info['scale'][0]:g})"
    ]
    lines.append(f"  {len(kept)} parts kept" + (f", left out: {', '.join(left)}" if left else ""))
    declared = [
        f"unit {info['declared_unit_m']:g} m" if info.get("declared_unit_m") else "",
        f"up axis {info['declared_up_axis']}" if info.get("declared_up_axis") else "",
    ]
    declared = [d for d in declared if d]
    if declared:
        lines.append(f"  the file declares {', '.join(declared)} (reported, not applied)")
    return lines + lines_guess


def _guess_lines(m) -> list[str]:
    """'up axis guess' when another up_axis looks better than the entry's."""
    ranked = up_axis_guess(m.mesh, m.info)
    best, ok, area = ranked[0]
    now = next(c for c in ranked if c[0] == m.info["up_axis"])
    if best == now[0] or not ok or (now[1] and area < 1.5 * now[2]):
        return []
    state = "looks upside down" if not now[1] else f"finds {now[2]:.1f} m² of floor"
    return [
        f"  up axis guess: {best!r} (finds {area:.1f} m² of floor); the entry's {now[0]!r} {state}"
    ]


def _levels(world) -> tuple[list[Level], float]:
    """Standable floor per height: the lowest standable cell of each vertical run is where
    the trunk stands over that column's floor, the occupied voxel under it is the floor."""
    st = np.asarray(world.standable)
    occ = np.asarray(world.occupied)
    below = np.zeros_like(st)
    below[:, :, 1:] = st[:, :, :-1]
    lowest = np.argwhere(st & ~below)
    k = np.arange(occ.shape[2], dtype=np.int32)
    support = np.maximum.accumulate(np.where(occ, k, np.int32(-1)), axis=2)
    ks = support[tuple(lowest.T)]
    ks = ks[ks >= 0]
    per_layer = np.bincount(ks, minlength=occ.shape[2]) * world.spec.voxel_size**2
    total = float(per_layer.sum())
    levels, between = [], 0.0
    for k, area in enumerate(per_layer):
        if area <= 0:
            continue
        if area >= max(0.5, LEVEL_SHARE * total):
            z = float(world.spec.index_to_world(np.array([0, 0, k]))[2])
            levels.append(Level(z, float(area)))
        else:
            between += float(area)
    return levels, between


def _region_rank(comp: Components, world, pose) -> int:
    try:
        cell = world.snap(world.seat(pose), "pose")
    except InvalidPoseError:
        return 0
    label = comp.at(cell)
    if not label:
        return 0
    return int(np.flatnonzero(comp.by_size() == label)[0]) + 1


def scene_report(scene: Scene, robot=None, voxel_size: float | None = None) -> SceneReport:
    """Inspect a loaded scene; with a robot (a loaded Quadruped), also build its maps and
    report where it can stand."""
    meshes = [m.mesh for m in scene.meshes]
    bounds = scene.bounds()
    extent = float(np.max(bounds[1] - bounds[0]))
    # A declared unit the entry's scale does not already match (it is never applied).
    declared = next(
        (
            m.info["declared_unit_m"]
            for m in scene.meshes
            if m.info.get("declared_unit_m")
            and abs(m.info["scale"][0] - m.info["declared_unit_m"]) > 1e-9
        ),
        None,
    )
    report = SceneReport(
        scene=scene,
        bounds=bounds,
        triangles=sum(len(m.faces) for m in meshes),
        points=sum(m.info.get("points", 0) for m in scene.meshes if m.info.get("kind") == "scan"),
        evidence=up_evidence(meshes),
        units=units_guess(extent, declared),
        warnings=list(scene.warnings),
    )
    if robot is None:
        return report
    from .planning.world import PlanningWorld

    world = PlanningWorld(scene, robot, voxel_size)
    comp = components(np.asarray(world.standable), world.spec)
    report.robot, report.voxel_size = robot.name, world.voxel_size
    report.levels, report.between_area = _levels(world)
    report.region_areas = [float(comp.areas[i]) for i in comp.by_size()]
    report.start_region = _region_rank(comp, world, scene.start)
    report.goal_region = _region_rank(comp, world, scene.goal)
    report.needs = world.needs()
    report.warnings += region_warnings(
        world.model, world.standable, world.occupied, comp, report
    )
    if report.same_region:
        cells = world.plan_global(scene.start, scene.goal).cells
        report.passages = world.narrowest_passages(cells)
    return report


def region_warnings(
    model, standable: np.ndarray, occupied: np.ndarray, comp: Components | None = None, report=None
) -> list[str]:
    """Warnings about the scene's default start and goal on a standable map (the model's grid,
    `standable` cells and `occupied` voxels on it): a pose where the robot cannot stand, or
    start and goal in regions no path joins (and what separates them, measured; kept in
    `report.separation` when a report is given)."""
    scene, spec = model.scene, model.spec
    cells, out = {}, []
    for name in ("start", "goal"):
        try:
            pose = model.seat(getattr(scene, name))
            cells[name] = snap_to_standable(standable, spec, pose.xyz, what=name)
        except InvalidPoseError as exc:
            out.append(str(exc))
    if len(cells) < 2:
        return out
    comp = comp or components(np.asarray(standable), spec)
    a, b = comp.at(cells["start"]), comp.at(cells["goal"])
    if a != b:
        needs = robot_needs(model.robot, model.standability, spec)
        sep = separation(
            occupied, spec, model.standability, standable, cells["start"], cells["goal"], needs
        )
        if report is not None:
            report.separation = sep
        out.append(
            f"start at {where(spec, cells['start'])} and goal at "
            f"{where(spec, cells['goal'])} stand in separate regions "
            f"({comp.areas[a]:.2f} m² and {comp.areas[b]:.2f} m²): no path can join them; "
            f"{sep.text}"
        )
    return out


def load_warnings(model, standable: np.ndarray, occupied: np.ndarray | None = None) -> list[str]:
    """What `plan` and `serve` print at load: the scene's own warnings, then the region
    check on a session's model and the standable cells of one of its snapshots (never the
    planner's live maps, which its thread may be rewriting); what separates start and goal
    is measured on `occupied` (default: the model's voxels, without boxes)."""
    occupied = model.grid.occupied if occupied is None else occupied
    return list(model.scene.warnings) + region_warnings(model, standable, occupied)


__all__ = ["Level", "SceneReport", "load_warnings", "region_warnings", "scene_report"]
