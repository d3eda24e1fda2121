"""`experiment study`: the user-study analogue of the paper's Fig. 9. One autonomous run, then N
simulated operators who each place one to three boxes near its clusters of high positional
weight; mean and 95 % bootstrap interval of each figure, guided against autonomous."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import paper, plots
from .executors import ExperimentError
from .operators import bootstrap_ci, draw_boxes, path_checker, weight_clusters
from .runner import (
    RunOptions,
    figure,
    md_table,
    open_report,
    run_trials,
    write_markdown,
    write_results,
)
from .shots import render_trial
from .trial import TrialSpec

FIGURES = (
    *plots.STUDY_METRICS,
    ("final_length_m", "final path length (m)"),
    ("total_time_s", "learning time (s)"),
    ("n_iterations", "iterations"),
)


def operator_specs(auto: dict, trials: int, seed: int, opts: RunOptions) -> list[dict]:
    """The guided trials: operator k draws its boxes from numpy's generator seeded (seed, k)."""
    spec = auto["spec"]
    pos = auto["weights"]["position"]
    clusters = weight_clusters(
        np.asarray(pos.get("xyz", []), float).reshape(-1, 3), np.asarray(pos["values"], float)
    )
    keep = [np.asarray(auto["start"]), np.asarray(auto["goal"])]
    feasible = path_checker(spec["scene"], spec["robot"], spec["voxel_size"]) if clusters else None
    out = []
    for k in range(trials):
        rng = np.random.default_rng([seed, k])
        boxes = draw_boxes(
            clusters,
            rng,
            standing_height=auto["standing_height"],
            keep_clear=keep,
            feasible=feasible,
        )
        out.append(
            TrialSpec(
                name=f"operator-{k + 1:02d}",
                scene=spec["scene"],
                robot=spec["robot"],
                voxel_size=spec["voxel_size"],
                boxes=tuple(boxes),
                max_iterations=opts.max_iterations,
                params=dict(opts.params),
                seed=seed,
                group="guided",
                extra={"operator": k + 1},
            ).to_dict()
        )
    return out


def summarize(auto: dict, guided: list[dict], seed: int) -> dict:
    """Per figure: the autonomous value, the guided mean and 95 % CI, and the change in %."""
    out = {}
    for key, _ in FIGURES:
        g = bootstrap_ci([r[key] for r in guided], seed=seed)
        a = auto[key]
        change = 100.0 * (g["mean"] - a) / a if g["mean"] is not None and a else None
        out[key] = {"autonomous": a, "guided": g, "change_pct": change}
    return out


def study(
    scene: str,
    robot: str | None,
    voxel_size: float | None,
    trials: int,
    seed: int,
    opts: RunOptions,
) -> Path:
    if trials < 1:
        raise ExperimentError(f"--trials must be at least 1, got {trials}")
    report = open_report("study", scene, opts)
    base = TrialSpec(
        name="autonomous",
        scene=scene,
        robot=robot,
        voxel_size=voxel_size,
        max_iterations=opts.max_iterations,
        params=dict(opts.params),
        group="autonomous",
    ).to_dict()
    (auto_rec,) = run_trials(report, [base], "autonomous run")
    if auto_rec["status"] != "ok":
        raise ExperimentError(f"the autonomous run {auto_rec['status']}: {auto_rec['error']}")
    auto = auto_rec["result"]
    specs = operator_specs(auto, trials, seed, opts)
    if not auto["position_weights"]:
        report.notes.append(
            "the autonomous run learned no positional weights, so the simulated operators had "
            "no clusters to aim at and placed no boxes: guided = autonomous here"
        )
    records = run_trials(report, specs, f"{trials} simulated operators")
    done = [r["result"] for r in records if r["status"] == "ok"]
    reached = [r for r in done if r["reached"]]
    summary = {
        "trials": trials,
        "seed": seed,
        "finished": len(done),
        "failed": [
            {"name": r["name"], "status": r["status"], "error": r["error"]}
            for r in records
            if r["status"] != "ok"
        ],
        "reached": len(reached),
        "outcomes": {
            o: sum(r["outcome"] == o for r in done) for o in sorted({r["outcome"] for r in done})
        },
        "boxes_per_operator": [len(r["spec"]["boxes"]) for r in done],
        "figures": summarize(auto, reached, seed),
    }
    label = f"{auto['versions']['scene']} / {auto['versions']['robot']}"
    rows = []
    for key, name in FIGURES:
        f = summary["figures"][key]
        g = f["guided"]
        ci = f"{g['lo']:.4g} – {g['hi']:.4g}" if g["mean"] is not None else None
        p_g = paper.FIG9["guided"].get(key)
        p_a = paper.FIG9["autonomous"].get(key)
        rows.append(
            [
                name,
                f["autonomous"],
                g["mean"],
                ci,
                f["change_pct"],
                p_a,
                p_g,
                100 * (p_g - p_a) / p_a if p_a else None,
            ]
        )
    sections = [
        f"Scene `{auto['versions']['scene']}`, robot `{auto['versions']['robot']}`, {trials} "
        f"simulated operators (seed {seed}); {len(done)} finished, {len(reached)} reached the "
        f"goal (statistics over those). Outcomes: {summary['outcomes']}. The autonomous run "
        f"{'converged' if auto['converged'] else 'did not converge'} in {auto['n_iterations']} "
        f"iterations; it {'reached' if auto['reached'] else 'did not reach'} the goal.",
        "",
        "## Guided against autonomous (Fig. 9)",
        "",
        md_table(
            [
                "figure",
                "autonomous",
                "guided mean",
                "95 % CI",
                "change %",
                "paper auto",
                "paper guided",
                "paper change %",
            ],
            rows,
        ),
        "",
        "The paper's guided figures are means over 10 people; its change in learned weights "
        "compares 183.1 against 314.",
        "",
        figure(
            report,
            "study",
            plots.study_distributions(
                auto,
                reached,
                summary["figures"],
                report.folder / "study.png",
                f"{trials} simulated operators, {label}",
            ),
            "Each operator's figures, the mean with its 95 % bootstrap CI, and the autonomous "
            "run (Fig. 9)",
        ),
        figure(
            report,
            "weights",
            plots.weight_dynamics(
                {"autonomous": auto, **({"operator-01": done[0]} if done else {})},
                report.folder / "weights.png",
                f"Weight dynamics, {label}",
            ),
            "Weights set per iteration, autonomous and the first operator",
        ),
    ]
    if opts.shots:
        png = report.folder / "map-autonomous.png"
        why = render_trial(auto, png)
        if why:
            report.notes.append(f"autonomous: {why}")
        else:
            sections.append(
                figure(
                    report,
                    "map-autonomous",
                    png,
                    "The autonomous run's weights: where operators put boxes",
                )
            )
    write_results(report, [auto_rec, *records], summary, {"fig9": paper.FIG9})
    write_markdown(report, f"Study of {trials} simulated operators: {label}", sections)
    return report.folder
