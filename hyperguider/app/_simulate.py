"""The Simulate button: `Session.simulate()` (a MuJoCo replay of the plan on show) in a worker
thread, since a replay takes seconds to minutes and neither viser's event loop nor the planner
may wait for it; its progress in the panel, its verdict as a notification and the simulated
trunk's trace drawn beside the planned path."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from ..errors import HyperGuiderError, SimulationError
from ._path_layer import polyline
from ._redraw import Redraw

if TYPE_CHECKING:
    from ..session import Session
    from ..sim import SimReport

log = logging.getLogger(__name__)

TRACE_COLOR = (235, 120, 20)
"""The simulated trunk's trace (the planned trunk path is drawn in the path layer's colours)."""
TRACE_NODE = "/simulated/trunk"


class Simulation:
    """The Simulate button's replays, one at a time, for the app's current session: handed
    the session getter, the server it draws the trace on (under the painter's lock), the
    panel's progress bar and result text, and the app's notify, report_error and redraw."""

    def __init__(
        self,
        session: Callable[[], Session],
        server: viser.ViserServer,
        panel: tuple[Any, Any],
        draw_lock: threading.RLock,
        notify: Callable[..., None],
        report_error: Callable[..., None],
        redraw: Callable[[Redraw], None],
    ) -> None:
        """`panel`: (progress bar, result markdown) handles the replay reports into."""
        self._session = session
        self._server = server
        self._bar, self._text = panel
        self._draw_lock = draw_lock
        self._notify, self._report_error, self._redraw = notify, report_error, redraw
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.report: SimReport | None = None
        """The last finished replay's `SimReport` (None before the first)."""

    def simulate(self, client=None) -> threading.Thread:
        """Start a replay of the latest plan; refused while one runs or before any plan."""
        with self._lock:
            if self._thread is not None and self._thread.is_alive():
                raise SimulationError("a simulation is running already")
            snap = self._session().snapshot()
            if snap.result is None or not snap.result.states:
                raise SimulationError("no completed plan to simulate yet (plan or learn first)")
            thread = threading.Thread(
                target=self._run, args=(client,), name="hyperguider-simulate", daemon=True
            )
            self._thread = thread
        thread.start()
        return thread

    def _run(self, client) -> None:
        bar, text = self._bar, self._text
        bar.value, bar.visible = 0.0, True
        text.content = "simulating…"

        def progress(fraction: float) -> None:
            bar.value = round(100.0 * float(fraction), 1)

        try:
            report = self._session().simulate(progress=progress)
        except HyperGuiderError as exc:
            text.content = ""
            self._report_error(f"simulate: {exc}", client=client)
            return
        except Exception as exc:  # a worker must not die silently
            log.exception("simulation failed")
            text.content = ""
            self._report_error(f"simulate: internal error {type(exc).__name__}: {exc}")
            return
        finally:
            bar.visible = False
        self.report = report
        self._draw_trace(report.trunk_trace)
        ok = report.reached and not report.fell
        verdict = "reached the goal" if report.reached else "did not reach the goal"
        fall = f", fell: {report.fall_reason}" if report.fell else ", did not fall"
        summary = (
            f"{verdict} ({report.goal_error_m:.2f} m off){fall}; tilt ≤ "
            f"{report.max_tilt_error_deg:.0f}°, slip ≤ {report.max_foot_slip_m * 100:.1f} cm"
        )
        text.content = f"**physics:** {summary} ({report.sim_time_s:.1f} s simulated)"
        self._notify("Simulated", summary, client=client, color="green" if ok else "red")
        self._redraw(Redraw.STATUS)

    def _draw_trace(self, points: np.ndarray) -> None:
        seg = polyline(points)
        with self._draw_lock:
            if len(seg):
                thickness = float(self._session().model.voxel_size) * 0.3
                self._server.scene.add_line_segments(
                    TRACE_NODE, seg, TRACE_COLOR, thickness=thickness
                )
            else:
                self._server.scene.remove_by_name(TRACE_NODE)


__all__ = ["Simulation"]
