"""Colour scales for the weight layers: one perceptual map (viridis-like) and its CSS legend.
The desktop app and the XR client (which gets `STOPS` in its scene frame) draw with the same."""

from __future__ import annotations

import numpy as np

STOPS = np.array(
    [
        (68, 1, 84),
        (72, 40, 120),
        (62, 74, 137),
        (49, 104, 142),
        (38, 130, 142),
        (31, 158, 137),
        (53, 183, 121),
        (109, 205, 89),
        (180, 222, 44),
        (253, 231, 37),
    ],
    dtype=float,
)
"""Control points of matplotlib's viridis (sampled), enough for a smooth linear interpolation."""


def colormap(values: np.ndarray, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """(N, 3) uint8 colours for `values` scaled from lo (dark) to hi (bright).

    Non-finite values get the low colour, so a bad weight can never break a draw call."""
    v = np.asarray(values, dtype=float).reshape(-1)
    if len(v) == 0:
        return np.zeros((0, 3), dtype=np.uint8)
    finite = v[np.isfinite(v)]
    lo = float(finite.min()) if lo is None and len(finite) else float(lo or 0.0)
    hi = float(finite.max()) if hi is None and len(finite) else float(hi or 1.0)
    span = hi - lo if hi > lo else 1.0
    t = np.nan_to_num((v - lo) / span, nan=0.0, posinf=1.0, neginf=0.0).clip(0.0, 1.0)
    x = t * (len(STOPS) - 1)
    i = np.minimum(x.astype(int), len(STOPS) - 2)
    f = (x - i)[:, None]
    rgb = STOPS[i] * (1 - f) + STOPS[i + 1] * f
    return rgb.round().astype(np.uint8)


def legend_html(title: str, lo: float, hi: float, unit: str = "") -> str:
    """A small gradient bar with its end values, for gui.add_html."""
    stops = ", ".join(f"rgb({r:.0f},{g:.0f},{b:.0f})" for r, g, b in STOPS)
    return (
        f'<div style="font-size:0.8em;padding:2px 0">{title}'
        f'<div style="height:10px;border-radius:3px;background:linear-gradient(to right, {stops})">'
        "</div>"
        f'<div style="display:flex;justify-content:space-between"><span>{lo:.3g}{unit}</span>'
        f"<span>{hi:.3g}{unit}</span></div></div>"
    )
