"""Screenshots of a finished trial (paper Figs. 5 and 7): the app's headless render with the
trial's boxes and learned weights restored, so the heatmap and the path it leads to show.

Rendering needs Chromium; without it (or on any render failure) the report says why instead of
failing the experiment."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


def _weights(cls, doc: dict, width: int):
    keys = np.asarray(doc.get("keys", []), dtype=np.int64).reshape(-1, width)
    values = np.asarray(doc.get("values", []), dtype=float)
    return cls.from_arrays(keys, values)


def render_trial(result: dict, out: Path, *, width: int = 1280, height: int = 720) -> str:
    """Write `out` (PNG) for one trial result; returns '' on success, else why not."""
    from ..app import RenderError, render_png
    from ..mapping import ActionWeights, PositionWeights

    spec = result["spec"]
    if spec.get("voxel_size") not in (None, result.get("voxel_size")):
        return "screenshot skipped: the app renders at the scene's voxel size only"

    def setup(app) -> None:
        session = app.session
        session.set_weights(
            _weights(PositionWeights, result["weights"]["position"], 3),
            _weights(ActionWeights, result["weights"]["action"], 4),
        )
        for b in spec.get("boxes", []):
            session.add_obstacle(b[:3], b[3:6], b[6])

    try:
        render_png(
            spec["scene"],
            Path(out),
            robot=spec.get("robot"),
            width=width,
            height=height,
            view="top",  # weights learned in a passage or behind a wall show from above
            setup=setup,
        )
    except RenderError as exc:
        return f"no screenshot: {exc}"
    except Exception as exc:  # the report must still be written
        log.exception("screenshot failed")
        return f"no screenshot: {type(exc).__name__}: {exc}"
    return ""
