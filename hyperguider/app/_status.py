"""The status panel's text and progress, as a pure function of a session snapshot (and the
app's own notes), so it can be tested without a server."""

from __future__ import annotations

from dataclasses import dataclass

from ..session import SessionSnapshot, Status


@dataclass(frozen=True)
class StatusView:
    """What the status panel shows."""

    text: str
    """Markdown status line."""
    busy: bool
    """Whether the progress bar is shown."""
    progress: float
    """Progress bar value in percent (0..99 while busy)."""
    summary: str | None
    """One line about the result on show, None when there is none."""


def status_text(
    snapshot: SessionSnapshot, *, edit_error: str = "", switching: bool = False
) -> StatusView:
    """The status panel for `snapshot`; `edit_error` is the last refused edit, `switching`
    whether a new session is being loaded."""
    status, detail = snapshot.status, snapshot.detail
    if switching:
        text = "**loading** a new scene…"
    elif status == Status.ERROR:
        text = f"**error**: {detail}"
    elif status == Status.LEARNING:
        text = f"**learning** – {detail or 'iteration 1'}"
    elif status == Status.PLANNING:
        text = "**planning**…"
    else:
        text = "**idle**"
    if edit_error and status != Status.ERROR:
        text += f"  \n⚠ {edit_error}"
    busy = status in (Status.PLANNING, Status.LEARNING) or switching
    progress = snapshot.progress
    value = 0.0
    if busy and progress is not None and progress.version == snapshot.state.version:
        value = 100.0 * progress.fraction
    summary = None
    if snapshot.result is not None:
        st = snapshot.result.stats
        summary = (
            f"iteration {st.index}: {st.path_states} states, {st.path_length_m:.2f} m, "
            f"{st.requests} requests, {st.time_s:.2f} s"
            + ("" if st.reached_goal else f" — goal not reached ({st.partial_reason})")
        )
    return StatusView(text, busy, min(99.0, max(0.0, value)), summary)


__all__ = ["StatusView", "status_text"]
