"""What every experiment command shares: its options, the report folder, running a batch of
trials with progress and the trial log, and writing results.json and report.md."""

from __future__ import annotations

import datetime as _dt
import json
import platform
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .executors import ExperimentError, make_executor
from .progress import trial_progress
from .store import TrialLog, run_batch
from .trial import planner_params

DEFAULT_ROOT = Path("hyperguider-reports")


@dataclass
class RunOptions:
    """How to run an experiment's trials and where its report goes."""

    out: Path | None = None
    """Report folder; None: a new one under hyperguider-reports/."""
    workers: int = 2
    executor: str = "local"
    """"local" (process pool) or "ray"."""
    address: str | None = None
    """Ray cluster address (with executor "ray")."""
    timeout_s: float | None = 900.0
    """Per trial; a trial past it is recorded as timed out."""
    resume: bool = False
    """Skip trials the report folder's log holds as finished."""
    quiet: bool = False
    shots: bool = True
    """Screenshots through the app's headless render (needs Chromium)."""
    max_iterations: int = 10
    params: dict = field(default_factory=dict)
    """Planner parameter overrides for every trial (LocalPlannerParams field -> value)."""


@dataclass
class Report:
    """A report folder being filled."""

    kind: str
    folder: Path
    options: RunOptions
    notes: list[str] = field(default_factory=list)
    """Things the reader must know (no screenshot, failed trials...), in report.md too."""
    figures: dict[str, str] = field(default_factory=dict)
    """Figure name -> file name in the folder."""
    log: TrialLog | None = None
    """The folder's trial log, opened by the first batch (later batches append to it)."""


def open_report(kind: str, label: str, opts: RunOptions) -> Report:
    if opts.timeout_s is not None and not opts.timeout_s > 0:
        raise ExperimentError(f"--timeout must be positive, got {opts.timeout_s}")
    if opts.max_iterations < 1:
        raise ExperimentError(f"--max-iterations must be at least 1, got {opts.max_iterations}")
    try:
        planner_params(opts.params)
    except (ValueError, TypeError) as exc:
        raise ExperimentError(f"--param: {exc}") from None
    if opts.out is not None:
        folder = Path(opts.out)
    else:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in label)
        folder = DEFAULT_ROOT / f"{kind}-{safe}-{stamp}"
    folder.mkdir(parents=True, exist_ok=True)
    return Report(kind, folder, opts)


def run_trials(report: Report, specs: list[dict], label: str) -> list[dict]:
    """Run (or, with --resume, reuse) the trials; one record per spec, in order."""
    opts = report.options
    executor = make_executor(
        opts.executor, workers=opts.workers, address=opts.address, timeout_s=opts.timeout_s
    )
    if report.log is None:
        report.log = TrialLog(report.folder, resume=opts.resume)
    with trial_progress(len(specs), label, quiet=opts.quiet) as step:
        records = run_batch(specs, executor, report.log, progress=step)
    for rec in records:
        if rec["status"] != "ok":
            first = rec["error"].splitlines()[0] if rec["error"] else ""
            report.notes.append(f"trial {rec['name']} {rec['status']}: {first}")
    return records


def environment() -> dict:
    """The versions a reader needs to repeat the run."""
    from importlib import metadata

    from .. import __version__

    out = {"hyperguider": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "numba", "pin", "coal", "example-robot-data", "ray"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    out["machine"] = f"{platform.system()} {platform.machine()}"
    return out


def write_results(report: Report, records: list[dict], summary: dict, paper: dict) -> Path:
    """results.json: every trial's record and figures, the summary, the paper's numbers."""
    doc = {
        "experiment": report.kind,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "environment": environment(),
        "options": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(report.options).items()
        },
        "summary": summary,
        "paper": paper,
        "figures": report.figures,
        "notes": report.notes,
        "trials": records,
    }
    path = report.folder / "results.json"
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def write_markdown(report: Report, title: str, sections: list[str]) -> Path:
    env = environment()
    head = [
        f"# {title}",
        "",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in env.items()),
        f"Executor: {report.options.executor}"
        + (f" ({report.options.workers} workers)" if report.options.executor == "local" else ""),
        "",
    ]
    if report.notes:
        head += ["**Notes**", ""] + [f"- {n}" for n in report.notes] + [""]
    path = report.folder / "report.md"
    path.write_text("\n".join(head + sections).rstrip() + "\n")
    return path


def md_table(header: list[str], rows: list[list]) -> str:
    def cell(v) -> str:
        if v is None:
            return "–"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def figure(report: Report, name: str, path: Path | None, caption: str) -> str:
    """Markdown for a figure in the folder (and its entry in results.json)."""
    if path is None:
        return ""
    report.figures[name] = Path(path).name
    return f"![{caption}]({Path(path).name})\n\n*{caption}*\n"
