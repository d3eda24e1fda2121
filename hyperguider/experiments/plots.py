"""The report's figures as PNG files (matplotlib, no display needed): weight dynamics per
iteration (paper Figs. 4 and 6), requests per iteration, and the study's distributions
(Fig. 9)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

STUDY_METRICS = (
    ("final_states", "final path length (states)"),
    ("mean_iteration_time_s", "mean time per iteration (s)"),
    ("requests", "total requests"),
    ("learned_weights", "learned weights (pos + act)"),
)
"""The four panels of Fig. 9, in its order."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _series(result: dict, key: str, *, from_zero: bool = False) -> tuple[list, list]:
    """Per-iteration values; from_zero prepends iteration 0 (empty weight maps)."""
    its = result.get("iterations", [])
    x, y = [r["index"] for r in its], [r.get(key, 0) for r in its]
    return ([0, *x], [0, *y]) if from_zero else (x, y)


def weight_dynamics(runs: dict[str, dict], out: Path, title: str) -> Path:
    """(a) positional and (b) action weights learned, after each iteration, one line per run;
    dashed: the weights' total mass on the right axis."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, (key, mass, what) in zip(
        axes,
        (
            ("position_weights", "position_mass", "(a) positional weights"),
            ("action_weights", "action_mass", "(b) action weights"),
        ),
        strict=True,
    ):
        twin = ax.twinx()
        for k, (label, res) in enumerate(runs.items()):
            colour = f"C{k}"
            x, y = _series(res, key, from_zero=True)
            ax.plot(x, y, "o-", color=colour, label=f"{label}: count")
            x, m = _series(res, mass, from_zero=True)
            twin.plot(x, m, "x--", color=colour, alpha=0.5, label=f"{label}: mass")
        ax.set_ylim(bottom=0)
        twin.set_ylim(bottom=0)
        ax.set_title(what)
        ax.set_xlabel("iteration")
        ax.set_ylabel("weights set (count)")
        twin.set_ylabel("sum of weights (voxel units)", alpha=0.7)
        ax.xaxis.get_major_locator().set_params(integer=True)
        lines = ax.get_legend_handles_labels()
        more = twin.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], loc="lower right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, out, plt)


def requests_per_iteration(runs: dict[str, dict], out: Path, title: str) -> Path:
    """Global-plan requests of each iteration, one bar group per run (log scale)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    width = 0.8 / max(1, len(runs))
    for k, (label, res) in enumerate(runs.items()):
        x, y = _series(res, "requests")
        ax.bar(np.asarray(x) + (k - (len(runs) - 1) / 2) * width, y, width, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("iteration")
    ax.set_ylabel("requests (local -> global)")
    ax.set_title(title)
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.legend()
    fig.tight_layout()
    return _save(fig, out, plt)


def study_distributions(
    auto: dict | None, guided: list[dict], stats: dict, out: Path, title: str
) -> Path:
    """Fig. 9's four panels: each simulated operator's figure (dots), the mean and its 95 %
    bootstrap interval (bar), and the autonomous run (red line)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 4, figsize=(13, 3.6))
    rng = np.random.default_rng(0)  # horizontal jitter of the dots only
    for ax, (key, label) in zip(axes, STUDY_METRICS, strict=True):
        vals = np.array([g[key] for g in guided], dtype=float)
        ax.scatter(rng.uniform(-0.15, 0.15, len(vals)), vals, s=14, alpha=0.7, label="operators")
        s = stats.get(key, {}).get("guided") or {}
        if s.get("mean") is not None:
            ax.errorbar(
                [0.4],
                [s["mean"]],
                yerr=[[s["mean"] - s["lo"]], [s["hi"] - s["mean"]]],
                fmt="s",
                color="k",
                capsize=5,
                label="mean, 95 % CI",
            )
        if auto is not None:
            ax.axhline(auto[key], color="C3", lw=1.5, label="autonomous")
        ax.set_xlim(-0.6, 0.8)
        ax.set_xticks([])
        ax.set_title(label, fontsize=10)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, out, plt)


def _save(fig, out: Path, plt) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
