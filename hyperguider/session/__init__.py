"""The session layer: the one owner of an operator's state and of the planner thread."""

from .core import PlanResult as PlanResult
from .core import Session as Session
from .core import SessionSnapshot as SessionSnapshot
from .events import EditApplied as EditApplied
from .events import Event as Event
from .events import GlobalPathReady as GlobalPathReady
from .events import IterationFinished as IterationFinished
from .events import LearningFinished as LearningFinished
from .events import LocalProgress as LocalProgress
from .events import PlanningFailed as PlanningFailed
from .events import StatusChanged as StatusChanged
from .state import EditState as EditState
