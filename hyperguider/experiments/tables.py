"""`experiment autonomous` (the paper's Table I) and `experiment guided` (Table II): one
learning run each, per-iteration tables beside the paper's, weight and request plots, and
screenshots of the learned heatmap and path."""

from __future__ import annotations

import math
from pathlib import Path

from . import paper, plots
from .executors import ExperimentError
from .runner import (
    Report,
    RunOptions,
    figure,
    md_table,
    open_report,
    run_trials,
    write_markdown,
    write_results,
)
from .shots import render_trial
from .trial import Box, TrialSpec


def _spec(name, group, scene, robot, voxel_size, boxes, opts: RunOptions) -> dict:
    return TrialSpec(
        name=name,
        scene=scene,
        robot=robot,
        voxel_size=voxel_size,
        boxes=tuple(boxes),
        max_iterations=opts.max_iterations,
        params=dict(opts.params),
        group=group,
    ).to_dict()


def iteration_table(result: dict, ref: dict | None) -> str:
    """Our iterations beside the paper's (ref: TABLE_I or TABLE_II, or None)."""
    its = result["iterations"]
    n = max(len(its), len(ref["time_s"]) if ref else 0)
    rows = []
    for i in range(n):
        it = its[i] if i < len(its) else None
        row = [i + 1]
        row += [
            it["time_s"] if it else None,
            ref["time_s"][i] if ref and i < len(ref["time_s"]) else None,
        ]
        row += [
            it["path_states"] if it else None,
            ref["path_states"][i] if ref and i < len(ref["path_states"]) else None,
        ]
        row += [round(it["path_length_m"], 2) if it else None]
        row += [
            it["requests"] if it else None,
            ref["requests"][i] if ref and i < len(ref["requests"]) else None,
        ]
        row += [it["position_weights"] if it else None, it["action_weights"] if it else None]
        row += [it["reached_goal"] if it else None]
        rows.append(row)
    header = [
        "iteration",
        "time s",
        "paper",
        "states",
        "paper",
        "length m",
        "requests",
        "paper",
        "pos w",
        "act w",
        "goal",
    ]
    return md_table(header, rows)


def _outcome(res: dict) -> str:
    word = "converged" if res["converged"] else "did not converge"
    tail = "" if res["reached"] else f"; goal not reached ({res['error'] or res['outcome']})"
    return (
        f"{word} after {res['n_iterations']} iterations, {res['total_time_s']:.2f} s of "
        f"planning, {res['requests']} requests{tail}"
    )


def _figures(report: Report, runs: dict[str, dict], label: str) -> list[str]:
    out = [
        figure(
            report,
            "weights",
            plots.weight_dynamics(runs, report.folder / "weights.png", f"Weight dynamics, {label}"),
            "Weights set after each iteration (paper Figs. 4 and 6)",
        ),
        figure(
            report,
            "requests",
            plots.requests_per_iteration(
                runs, report.folder / "requests.png", f"Requests per iteration, {label}"
            ),
            "Requests from the local to the global planner per iteration",
        ),
    ]
    if report.options.shots:
        for name, res in runs.items():
            png = report.folder / f"map-{name}.png"
            why = render_trial(res, png)
            if why:
                report.notes.append(f"{name}: {why}")
            else:
                out.append(
                    figure(
                        report,
                        f"map-{name}",
                        png,
                        f"Learned positional weights and path, {name} (Figs. 5 and 7)",
                    )
                )
    else:
        report.notes.append("screenshots not taken (--no-shots)")
    return out


def _need_ok(records: list[dict]) -> list[dict]:
    bad = [r for r in records if r["status"] != "ok"]
    if bad:
        raise ExperimentError(
            f"trial {bad[0]['name']} {bad[0]['status']}: {bad[0]['error'].splitlines()[0]}"
        )
    return [r["result"] for r in records]


def autonomous(scene: str, robot: str | None, voxel_size: float | None, opts: RunOptions) -> Path:
    """Table I: learn from empty weights until the path length stops changing."""
    report = open_report("autonomous", scene, opts)
    records = run_trials(
        report,
        [_spec("autonomous", "autonomous", scene, robot, voxel_size, (), opts)],
        "autonomous",
    )
    (res,) = _need_ok(records)
    label = f"{res['versions']['scene']} / {res['versions']['robot']}"
    its = res["iterations"]
    summary = {
        "converged": res["converged"],
        "reached": res["reached"],
        "iterations": res["n_iterations"],
        "total_time_s": res["total_time_s"],
        "requests": res["requests"],
        "final_states": res["final_states"],
        "final_length_m": res["final_length_m"],
        "final_over_first_states": its[-1]["path_states"] / its[0]["path_states"]
        if its and its[0]["path_states"]
        else None,
        "last_over_first_time": its[-1]["time_s"] / its[0]["time_s"] if its else None,
    }
    sections = [
        f"Scene `{res['versions']['scene']}`, robot `{res['versions']['robot']}`, voxel "
        f"{res['voxel_size']:g} m: {_outcome(res)}.",
        "",
        "## Table I, ours beside the paper's",
        "",
        iteration_table(res, paper.TABLE_I),
        "",
        md_table(
            ["", "ours", "paper"],
            [
                ["total time s", res["total_time_s"], paper.TABLE_I["total_time_s"]],
                ["final / first path length", summary["final_over_first_states"], 399 / 430],
                ["last / first iteration time", summary["last_over_first_time"], 3.9 / 27.1],
            ],
        ),
        "",
        *_figures(report, {"autonomous": res}, label),
    ]
    write_results(report, records, summary, {"table_i": paper.TABLE_I})
    write_markdown(report, f"Autonomous learning (Table I): {label}", sections)
    return report.folder


def guided(
    scene: str,
    robot: str | None,
    voxel_size: float | None,
    boxes: list[Box] | None,
    opts: RunOptions,
) -> Path:
    """Table II: the scripted operator's boxes before iteration 1, against the autonomous run."""
    from ..scene import load_scene

    if boxes is None:
        loaded = load_scene(scene)
        boxes = [(*b.center, *b.size, b.yaw) for b in loaded.operator_boxes]
        if not boxes:
            raise ExperimentError(
                f"scene {loaded.name!r} scripts no operator boxes ([[operator_box]]); "
                "give them with --boxes"
            )
    report = open_report("guided", scene, opts)
    specs = [
        _spec("autonomous", "autonomous", scene, robot, voxel_size, (), opts),
        _spec("guided", "guided", scene, robot, voxel_size, boxes, opts),
    ]
    records = run_trials(report, specs, "guided vs autonomous")
    auto, guide = _need_ok(records)
    label = f"{guide['versions']['scene']} / {guide['versions']['robot']}"
    summary = compare(auto, guide)
    rows = [
        [k, summary[k]["autonomous"], summary[k]["guided"], summary[k]["change_pct"]]
        for k in (
            "iteration1_time_s",
            "total_time_s",
            "requests",
            "final_states",
            "final_length_m",
            "learned_weights",
            "iterations",
        )
    ]
    box_rows = [
        [i + 1, *(round(v, 3) for v in b[:6]), round(math.degrees(b[6]), 1)]
        for i, b in enumerate(boxes)
    ]
    sections = [
        f"Scene `{guide['versions']['scene']}`, robot `{guide['versions']['robot']}`. "
        f"Autonomous: {_outcome(auto)}. Guided: {_outcome(guide)}.",
        "",
        "## The operator's boxes (placed before iteration 1)",
        "",
        md_table(["box", "cx", "cy", "cz", "sx", "sy", "sz", "yaw deg"], box_rows),
        "",
        "## Table II, ours beside the paper's",
        "",
        iteration_table(guide, paper.TABLE_II),
        "",
        "## Guided against autonomous",
        "",
        md_table(["figure", "autonomous", "guided", "change %"], rows),
        "",
        "The paper: iteration 1 took 6.6 s guided against 27.1 s autonomous (75.6 % less; its "
        "text says 32.3 %), the total 30.7 s against 39.7 s, and the guided path was 71 states "
        "(17.8 %) longer. What the guidance cost here: "
        f"{_cost_sentence(summary)}",
        "",
        *_figures(report, {"autonomous": auto, "guided": guide}, label),
    ]
    write_results(report, records, summary, {"table_i": paper.TABLE_I, "table_ii": paper.TABLE_II})
    write_markdown(report, f"Guided learning (Table II): {label}", sections)
    return report.folder


def compare(auto: dict, guide: dict) -> dict:
    """Each headline figure for both runs and the change in percent (guided vs autonomous)."""

    def first_time(r):
        return r["iterations"][0]["time_s"] if r["iterations"] else None

    out = {}
    for key, get in (
        ("iteration1_time_s", first_time),
        ("total_time_s", lambda r: r["total_time_s"]),
        ("requests", lambda r: r["requests"]),
        ("final_states", lambda r: r["final_states"]),
        ("final_length_m", lambda r: r["final_length_m"]),
        ("learned_weights", lambda r: r["learned_weights"]),
        ("iterations", lambda r: r["n_iterations"]),
    ):
        a, g = get(auto), get(guide)
        change = 100.0 * (g - a) / a if a not in (None, 0) and g is not None else None
        out[key] = {"autonomous": a, "guided": g, "change_pct": change}
    out["reached"] = {"autonomous": auto["reached"], "guided": guide["reached"]}
    out["converged"] = {"autonomous": auto["converged"], "guided": guide["converged"]}
    return out


def _cost_sentence(s: dict) -> str:
    if not s["reached"]["guided"]:
        return "the guided run did not reach the goal."
    if not s["reached"]["autonomous"]:
        return "the autonomous run did not reach the goal at all, the guided one did."
    d = s["final_length_m"]
    speed = s["total_time_s"]["change_pct"]
    return (
        f"a final path {d['change_pct']:+.1f} % as long ({d['autonomous']:.2f} m -> "
        f"{d['guided']:.2f} m) for a total planning time {speed:+.1f} %."
    )
