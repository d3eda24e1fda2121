"""The Simulate button: `Session.simulate()` (a MuJoCo replay of the plan on show) in a worker
thread, since a replay takes seconds to minutes and neither viser's event loop nor the planner
may wait for it; its progress in the panel, its verdict as a notification and the simulated
trunk's trace drawn beside the planned path."""

from __future__ import annotations

import logging
import threading

import numpy as np

from ..errors import HyperGuiderError, SimulationError
from ._path_layer import polyline
from ._redraw import Redraw

log = logging.getLogger(__name__)

TRACE_COLOR = (235, 120, 20)
"""The simulated trunk's trace (the planned trunk path is drawn in the path layer's colours)."""
TRACE_NODE = "/simulated/trunk"


class Simulation:
    """Mixed into OperatorApp, which provides session, server, controls, painter, notify and
    report_error."""

    _sim_thread: threading.Thread | None = None
    sim_report = None
    """The last finished replay's `SimReport` (None before the first)."""

    def simulate(self, client=None) -> threading.Thread:
        """Start a replay of the latest plan; refused while one runs or before any plan."""
        with self._lock:
            if self._sim_thread is not None and self._sim_thread.is_alive():
                raise SimulationError("a simulation is running already")
            snap = self.session.snapshot()
            if snap.result is None or not snap.result.states:
                raise SimulationError("no completed plan to simulate yet (plan or learn first)")
            thread = threading.Thread(
                target=self._simulate_run, args=(client,), name="hyperguider-simulate", daemon=True
            )
            self._sim_thread = thread
        thread.start()
        return thread

    def _simulate_run(self, client) -> None:
        bar, text = self.controls.sim_progress, self.controls.sim_result
        bar.value, bar.visible = 0.0, True
        text.content = "simulating…"

        def progress(fraction: float) -> None:
            bar.value = round(100.0 * float(fraction), 1)

        try:
            report = self.session.simulate(progress=progress)
        except HyperGuiderError as exc:
            text.content = ""
            self.report_error(f"simulate: {exc}", client=client)
            return
        except Exception as exc:  # a worker must not die silently
            log.exception("simulation failed")
            text.content = ""
            self.report_error(f"simulate: internal error {type(exc).__name__}: {exc}")
            return
        finally:
            bar.visible = False
        self.sim_report = report
        self._draw_trace(report.trunk_trace)
        ok = report.reached and not report.fell
        verdict = "reached the goal" if report.reached else "did not reach the goal"
        fall = f", fell: {report.fall_reason}" if report.fell else ", did not fall"
        summary = (
            f"{verdict} ({report.goal_error_m:.2f} m off){fall}; tilt ≤ "
            f"{report.max_tilt_error_deg:.0f}°, slip ≤ {report.max_foot_slip_m * 100:.1f} cm"
        )
        text.content = f"**physics:** {summary} ({report.sim_time_s:.1f} s simulated)"
        self.notify("Simulated", summary, client=client, color="green" if ok else "red")
        self.request_redraw(Redraw.STATUS)

    def _draw_trace(self, points: np.ndarray) -> None:
        seg = polyline(points)
        with self.painter.lock:
            if len(seg):
                thickness = float(self.session.model.voxel_size) * 0.3
                self.server.scene.add_line_segments(
                    TRACE_NODE, seg, TRACE_COLOR, thickness=thickness
                )
            else:
                self.server.scene.remove_by_name(TRACE_NODE)


__all__ = ["Simulation"]
