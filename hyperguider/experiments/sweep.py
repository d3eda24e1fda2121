"""`experiment sweep`: every scene x robot x voxel size asked for, one learning run per cell —
the project's regression and coverage table."""

from __future__ import annotations

from pathlib import Path

from .executors import ExperimentError
from .runner import RunOptions, md_table, open_report, run_trials, write_markdown, write_results
from .trial import TrialSpec


def cells(
    scenes: list[str], robots: list[str | None], voxel_sizes: list[float | None], opts: RunOptions
) -> list[dict]:
    """One trial spec per cell, scenes outermost. A robot or voxel size of None means the
    scene's own."""
    if not scenes or not robots or not voxel_sizes:
        raise ExperimentError("a sweep needs at least one scene, robot and voxel size")
    out = []
    for scene in scenes:
        for robot in robots:
            for vs in voxel_sizes:
                name = f"{scene}/{robot or 'default'}/{'default' if vs is None else f'{vs:g}'}"
                out.append(
                    TrialSpec(
                        name=name,
                        scene=scene,
                        robot=robot,
                        voxel_size=vs,
                        max_iterations=opts.max_iterations,
                        params=dict(opts.params),
                        group="cell",
                    ).to_dict()
                )
    return out


def sweep(
    scenes: list[str], robots: list[str | None], voxel_sizes: list[float | None], opts: RunOptions
) -> Path:
    report = open_report("sweep", f"{len(scenes)}x{len(robots)}x{len(voxel_sizes)}", opts)
    specs = cells(scenes, robots, voxel_sizes, opts)
    records = run_trials(report, specs, f"{len(specs)} cells")
    rows, table = [], []
    for spec, rec in zip(specs, records, strict=True):
        res = rec["result"] or {}
        v = res.get("versions", {})
        row = {
            "scene": spec["scene"],
            "robot": v.get("robot", spec["robot"] or "(scene's)"),
            "voxel_size": res.get("voxel_size", spec["voxel_size"]),
            "status": rec["status"],
            "outcome": res.get("outcome", rec["status"]),
            "converged": res.get("converged"),
            "reached": res.get("reached"),
            "iterations": res.get("n_iterations"),
            "time_s": res.get("total_time_s"),
            "requests": res.get("requests"),
            "final_states": res.get("final_states"),
            "error": (rec["error"] or res.get("error", "")).splitlines()[0][:80]
            if (rec["error"] or res.get("error"))
            else "",
        }
        rows.append(row)
        table.append(
            [
                row[k]
                for k in (
                    "scene",
                    "robot",
                    "voxel_size",
                    "outcome",
                    "converged",
                    "reached",
                    "iterations",
                    "time_s",
                    "requests",
                    "final_states",
                    "error",
                )
            ]
        )
    ok = sum(bool(r["reached"]) for r in rows)
    sections = [
        f"{len(rows)} cells; {ok} reached the goal, "
        f"{sum(bool(r['converged']) for r in rows)} converged, "
        f"{sum(r['status'] != 'ok' for r in rows)} failed or timed out.",
        "",
        md_table(
            [
                "scene",
                "robot",
                "voxel m",
                "outcome",
                "converged",
                "reached",
                "iterations",
                "time s",
                "requests",
                "final states",
                "error",
            ],
            table,
        ),
    ]
    write_results(report, records, {"cells": rows}, {})
    write_markdown(report, "Sweep: scenes x robots x voxel sizes", sections)
    return report.folder
