"""The project's exceptions: one base class so callers (CLI, session, front ends) can catch
everything HyperGuider raises on purpose, and specific subclasses for what went wrong."""

from __future__ import annotations


class HyperGuiderError(Exception):
    """Base class of every error HyperGuider raises on purpose."""


class SceneError(HyperGuiderError, ValueError):
    """A scene file or scene description is malformed (names the file, the key and the problem)."""


class RobotError(HyperGuiderError, ValueError):
    """A robot name is unknown or a URDF is not a usable quadruped."""


class PlanningError(HyperGuiderError):
    """Planning could not run (bad start/goal, inconsistent inputs)."""


class InvalidPoseError(PlanningError, ValueError):
    """A start, goal or waypoint is out of the map, not finite, or inside an obstacle."""


class PlanningCancelled(PlanningError):
    """A search or planning run was stopped because its result became stale."""


class NoPathError(PlanningError):
    """The goal cannot be reached from the start on the traversable cells."""


class MapError(HyperGuiderError, ValueError):
    """An obstacle box, weight or weights file handed to the mapping layer is invalid."""


class StorageError(HyperGuiderError):
    """A project file could not be written (missing folder, disk full, permissions)."""


class SessionError(HyperGuiderError, ValueError):
    """A session edit or session file is invalid (unknown obstacle id, corrupt file, ...)."""


def type_name(value: object, *, mapping: str = "an object") -> str:
    """What a parsed value is, for error messages: 'an integer', 'an array', ... (`mapping`
    names a dict: 'an object' in JSON, 'a table' in TOML)."""
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: mapping,
        type(None): "null",
    }
    return names.get(type(value), type(value).__name__)


class ExportError(HyperGuiderError, ValueError):
    """A plan cannot be exported (no plan yet, unknown format, a missing optional package)."""


class SimulationError(HyperGuiderError):
    """A physics replay cannot run: the `sim` extra is missing, or the model cannot be built."""
