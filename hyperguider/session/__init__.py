"""The session layer: the one owner of an operator's state and of the planner thread."""

from .autosave import Autosaver as Autosaver
from .core import PlanResult as PlanResult
from .core import Session as Session
from .core import load_session as load_session
from .events import EditApplied as EditApplied
from .events import Event as Event
from .events import GlobalPathReady as GlobalPathReady
from .events import IterationFinished as IterationFinished
from .events import LearningFinished as LearningFinished
from .events import LocalProgress as LocalProgress
from .events import OperatorNotice as OperatorNotice
from .events import PlanningFailed as PlanningFailed
from .events import PreviewReady as PreviewReady
from .events import StatusChanged as StatusChanged
from .fileformat import SceneRef as SceneRef
from .fileformat import SessionFile as SessionFile
from .fileformat import write_session_file as write_session_file
from .jobs import JobKind as JobKind
from .jobs import Progress as Progress
from .jobs import Status as Status
from .persist import resume_into as resume_into
from .persist import save_session as save_session
from .reader import read_session_file as read_session_file
from .scheduler import StandableMap as StandableMap
from .snapshot import SessionSnapshot as SessionSnapshot
from .state import EditState as EditState
