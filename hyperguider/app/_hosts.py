"""What each panel component needs from the app, as Protocols: the component is typed against
the few members it uses, so it can be built (and tested) on anything that has them, and the
app's other parts stay out of its reach. `OperatorApp` satisfies every one."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import viser

from ..session import Session


@runtime_checkable
class GuardHost(Protocol):
    """A viser server and the guard that turns a callback's errors into notices."""

    server: viser.ViserServer

    def guard(self, what: str, fn: Callable[[Any], Any]) -> Callable[[Any], Any]: ...


@runtime_checkable
class ClickHost(GuardHost, Protocol):
    """What click-to-place needs (`_click_tools.py`)."""

    @property
    def session(self) -> Session: ...

    def add_box(self, center=None, size=..., yaw: float = ..., *, client=None) -> int: ...

    def add_waypoint(self, position=None) -> int: ...

    def clear_edit_error(self) -> None: ...


@runtime_checkable
class HotkeyHost(GuardHost, Protocol):
    """What the hotkeys need (`_hotkeys.py`)."""

    @property
    def session(self) -> Session: ...

    def undo(self) -> bool: ...

    def redo(self) -> bool: ...

    def learn(self, max_iterations: int = ...) -> None: ...

    def toggle_play(self) -> bool: ...


@runtime_checkable
class UploadHost(GuardHost, Protocol):
    """What the upload button needs (`_upload.py`)."""

    export_dir: Path

    def report_error(self, message: str, *, notify: bool = ..., client=None) -> None: ...

    def notify(self, title: str, body: str, *, client=None, color: str = ...) -> None: ...

    def switch(self, scene=None, robot=None, voxel_size=None, *, wait=False) -> Any: ...

    def load(self, path: str | Path) -> Any: ...


@runtime_checkable
class PanelHost(ClickHost, HotkeyHost, UploadHost, Protocol):
    """What the whole panel needs (`_controls.py`): the operator's actions, the file actions
    and the two layers its sliders drive; it hands the narrower hosts above on."""

    scene_layer: Any
    robot_layer: Any
    edit_layer: Any

    def simulate(self, client=None) -> Any: ...

    def iterate(self) -> None: ...

    def reset_weights(self) -> None: ...

    def clear_obstacles(self) -> None: ...

    def set_layer(self, key: Any, visible: bool) -> None: ...

    def resize_obstacle(self, oid: int, size) -> None: ...

    def turn_obstacle(self, oid: int, yaw: float) -> None: ...

    def remove_obstacle(self, oid: int) -> None: ...

    def remove_waypoint(self, wid: int) -> None: ...

    def save(self, name: str | None = None) -> Path: ...

    def screenshot(self, client=None) -> Any: ...

    def export_html(self, client=None) -> Any: ...

    def export_path(self, client=None, suffix: str = ...) -> Any: ...


__all__ = ["ClickHost", "GuardHost", "HotkeyHost", "PanelHost", "UploadHost"]
