"""Write the built-in indoor scenes (`apartment.toml`, `office.toml`) from their floor plans.

    python scenes/tools/make_indoor.py            # rewrites scenes/apartment.toml, office.toml
    python scenes/tools/make_indoor.py --route hall-bath --out /tmp/r.toml  # one route's start/goal

The files are what ships; this script only saves writing every wall segment and door leaf by
hand (see indoor_plans.py for the plans and the door geometry).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from indoor_plans import PLANS, Plan, Route, leaf_box, wall_boxes  # noqa: E402

SCENES = Path(__file__).resolve().parents[1]
TRUNK_Z = 0.28
"""go1's standing trunk height: the poses' z on a floor at z = 0."""


def _v(xs) -> str:
    """A TOML array of numbers to 0.1 mm, without trailing zeros."""
    return "[" + ", ".join(f"{x:.4f}".rstrip("0").rstrip(".") for x in xs) + "]"


def _box(name: str, center, size, yaw: float = 0.0, terrain: str = "concrete") -> str:
    lines = ["[[box]]", f'name = "{name}"', f"center = {_v(center)}", f"size = {_v(size)}"]
    if abs(yaw) > 1e-9:
        lines.append(f"yaw_deg = {yaw:.4f}")
    if terrain != "concrete":
        lines.append(f'terrain = "{terrain}"')
    return "\n".join(lines) + "\n"


def _header(plan: Plan, route: Route) -> str:
    doors = {d.name: d for w in plan.walls for d in w.doors}
    desc = ", ".join(
        f"{d.name} {d.hi - d.lo:.2f} m "
        + ("doorway" if d.open_deg is None else f"leaf at {d.open_deg:g} deg")
        for d in doors.values()
    )
    routes = "\n".join(
        f"#   {r.name}: start {_v(r.start)}, goal {_v(r.goal)} (through {', '.join(r.doors)})"
        for r in plan.routes
    )
    return (
        "# Written by scenes/tools/make_indoor.py from indoor_plans.py: edit the plan, not this.\n"
        f"# Modelled after {plan.kind}. Doors (clear frame width, leaf): {desc}.\n"
        f"# Routes (trunk x, y; z = {TRUNK_Z} on the floor), see docs/scenes.md:\n{routes}\n"
        f"# The start and goal below are route '{route.name}'.\n\n"
    )


def scene_toml(plan: Plan, route: Route | None = None, scan: str | None = None) -> str:
    """The scene file of `plan` with `route`'s start and goal (default: its first route);
    with `scan`, a [[scan]] scene of that point cloud instead of the geometry."""
    route = route or plan.routes[0]
    name = plan.name + ("-scan" if scan else "")
    desc = plan.description
    if scan:
        desc = f"A noisy point cloud of the {plan.name} scene (1 cm noise, stray points)"
    sx, sy = plan.size
    out = [_header(plan, route)]
    out.append(
        f'[scene]\nname = "{name}"\ndescription = "{desc}"\nvoxel_size = 0.05\nrobot = "go1"\n'
        f"cut_above = 1.2\n\n"
    )
    for key, xy in (("start", route.start), ("goal", route.goal)):
        out.append(f"[scene.{key}]\nposition = {_v((*xy, TRUNK_Z))}\n\n")
    if scan:
        out.append(f'[[scan]]\nname = "scan"\nfile = "{scan}"\nscale = "mm"\n')
        return "".join(out)
    out.append(f'[scene.ground]\nmin = [0, 0]\nmax = {_v((sx, sy))}\nterrain = "wood"\n\n')
    for w in plan.walls:
        for name, c, s in wall_boxes(w):
            out.append(_box(name, c, s) + "\n")
        for d in w.doors:
            if d.open_deg is not None:
                c, s, yaw = leaf_box(w, d)
                out.append(_box(f"door-{d.name}", c, s, yaw, "wood") + "\n")
    for name, c, s, terrain in plan.furniture:
        out.append(_box(name, c, s, 0.0, terrain) + "\n")
    return "".join(out).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", choices=sorted(PLANS), default=None)
    ap.add_argument("--route", default=None, help="write this route's start/goal (with --out)")
    ap.add_argument("--out", default=None, help="output file (default: the built-in's)")
    args = ap.parse_args(argv)
    if args.route:
        hits = [(p, r) for p in PLANS.values() for r in p.routes if r.name == args.route]
        if not hits or not args.out:
            names = [r.name for p in PLANS.values() for r in p.routes]
            ap.error(f"--route needs --out and one of {names}")
        plan, route = hits[0]
        Path(args.out).write_text(scene_toml(plan, route))
        return 0
    for plan in PLANS.values():
        if args.plan and plan.name != args.plan:
            continue
        (SCENES / f"{plan.name}.toml").write_text(scene_toml(plan))
        scan = f"meshes/{plan.name}-scan.ply"
        (SCENES / f"{plan.name}-scan.toml").write_text(scene_toml(plan, scan=scan))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
