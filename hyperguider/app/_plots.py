"""Live uPlot charts of the learning run, one row per iteration: computation time, path length,
global plan requests and learned-weight counts (the paper's Figs. 4 and 6)."""

from __future__ import annotations

import numpy as np
import viser

_CHARTS = (
    ("time per iteration (s)", (("time_s", "time s", "#1f77b4"),)),
    ("path length (local states)", (("path_states", "states", "#ff7f0e"),)),
    ("global plan requests", (("requests", "requests", "#2ca02c"),)),
    (
        "learned weights",
        (("position_weights", "positional", "#9467bd"), ("action_weights", "action", "#d62728")),
    ),
)


def history_arrays(history) -> dict[str, np.ndarray]:
    """Columns of the iteration history as float arrays (NaN where a value is missing)."""
    cols = {"index": np.array([float(h.index) for h in history])}
    for _, series in _CHARTS:
        for attr, _, _ in series:
            vals = [getattr(h, attr, np.nan) for h in history]
            cols[attr] = np.array([np.nan if v is None else float(v) for v in vals], dtype=float)
    return cols


class PlotsPanel:
    """Four small charts in the GUI (shared by every client)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.handles: list[viser.GuiUplotHandle] = []
        empty = np.zeros(0)
        for title, series in _CHARTS:
            self.handles.append(
                gui.add_uplot(
                    data=(empty,) * (1 + len(series)),
                    series=(
                        {"label": "iteration"},
                        *({"label": lab, "stroke": col, "width": 2} for _, lab, col in series),
                    ),
                    title=title,
                    scales={"x": {"time": False}},
                    aspect=2.0,
                )
            )
        self.rows = 0

    def update(self, history) -> None:
        cols = history_arrays(history)
        for handle, (_, series) in zip(self.handles, _CHARTS, strict=True):
            handle.data = (cols["index"], *(cols[attr] for attr, _, _ in series))
        self.rows = len(history)
