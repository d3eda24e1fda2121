"""Every built-in robot on one scene (default stairs10): the learning loop to convergence, and
the final path replayed by the independent validator (tests/path_validator.py: no shape but a
foot's contact element more than 5 mm in the scene, >= 3 supporting feet in every state).

    python benchmarks/bench_robots.py [--scene stairs10] [--robots go1,a1,...]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from path_validator import PathValidator, states_document  # noqa: E402

from hyperguider import Session  # noqa: E402
from hyperguider.robot import list_robots, package_share_dir  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="stairs10")
    ap.add_argument("--robots", default=",".join(name for name, _ in list_robots()))
    args = ap.parse_args()
    print(
        f"# bench_robots  {datetime.date.today()}  {platform.platform()}  cpus={os.cpu_count()}"
        f"  load={os.getloadavg()[0]:.1f}  scene={args.scene}"
    )
    print()
    print(
        "| robot | converged | goal | iterations | requests per iteration | states | "
        "learning s | validator: failing states | deepest non-foot shape | fewest feet down |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        t0 = time.perf_counter()
        with Session(args.scene, robot, autoplan=False) as s:
            setup = time.perf_counter() - t0
            result = s.learn(10)
            its = result.iterations
            mesh = s.world.mesh
            v = PathValidator(
                str(s.robot.urdf_path), [str(package_share_dir())], mesh.vertices, mesh.faces
            )
            docs, names = states_document(s.robot, s.snapshot().result.states)
            rep = v.check(docs, names)
            print(
                f"| {robot} | {'yes' if result.converged else 'no'} | "
                f"{'yes' if its[-1].reached_goal else 'no'} | {len(its)} | "
                f"{', '.join(str(it.requests) for it in its)} | {its[-1].path_states} | "
                f"{result.total_time_s:.2f} | {len(rep.failures)} of {len(rep.states)} | "
                f"{rep.worst_penetration * 1000:.1f} mm | {rep.min_support} |",
                flush=True,
            )
            del setup


if __name__ == "__main__":
    main()
