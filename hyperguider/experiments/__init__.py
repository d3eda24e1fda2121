"""Experiments: the paper's Tables I and II, the user-study analogue of its Fig. 9 and a
scenes x robots x voxel sizes sweep, each writing a report folder (report.md, results.json,
PNG plots, screenshots). Trials are pure functions of their spec and run in a local process
pool or on a Ray cluster (`pip install "hyperguider[cluster]"`). See docs/experiments.md."""

from .executors import ExperimentError as ExperimentError
from .executors import LocalExecutor as LocalExecutor
from .executors import RayExecutor as RayExecutor
from .runner import RunOptions as RunOptions
from .study import study as study
from .sweep import sweep as sweep
from .tables import autonomous as autonomous
from .tables import guided as guided
from .trial import TrialSpec as TrialSpec
from .trial import non_timing as non_timing
from .trial import run_trial as run_trial

__all__ = [
    "ExperimentError",
    "LocalExecutor",
    "RayExecutor",
    "RunOptions",
    "TrialSpec",
    "autonomous",
    "guided",
    "non_timing",
    "run_trial",
    "study",
    "sweep",
]
