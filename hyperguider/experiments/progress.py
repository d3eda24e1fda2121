"""Per-trial progress on the terminal (rich), or nothing with --quiet."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator


@contextlib.contextmanager
def trial_progress(
    total: int, label: str, *, quiet: bool
) -> Iterator[Callable[[dict, bool], None]]:
    """A callback(record, skipped) that advances a bar and prints one line per trial."""
    if quiet or total == 0:
        yield lambda rec, skipped: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        transient=False,
    ) as bar:
        task = bar.add_task(label, total=total)

        def step(rec: dict, skipped: bool) -> None:
            res = rec.get("result") or {}
            if skipped:
                what = "skipped (finished before)"
            elif rec["status"] != "ok":
                what = f"[red]{rec['status']}[/red]: {rec['error'].splitlines()[0][:100]}"
            else:
                what = (
                    f"{res.get('outcome')}  {res.get('n_iterations')} it  "
                    f"{res.get('final_states')} states  {res.get('requests')} req  "
                    f"{res.get('total_time_s', 0):.1f} s"
                )
            bar.console.print(f"  {rec['name']:<24} {what}", highlight=False)
            bar.advance(task)

        yield step
