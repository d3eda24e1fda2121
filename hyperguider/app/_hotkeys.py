"""Hotkeys: viser 1.1.1's command palette commands (`gui.add_command(hotkey=..., modifier=...)`).

viser has no keyboard events on the Python side; its command palette (Ctrl/Cmd+K) is the one
keyboard path it offers: each registered command can carry a hotkey, which the page binds
(Mantine's `useHotkeys`, not while typing in a text or number field) and which reaches the
server as a trigger over the same websocket as a button press. The keys are chosen clear of
viser's own: W/A/S/D/Q/E and the arrow keys move the camera."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, cast

import viser

from ._click_tools import TOOLS
from ._hosts import HotkeyHost


@dataclass(frozen=True)
class Hotkey:
    label: str
    key: str
    modifier: str | None
    description: str


HOTKEYS = (
    Hotkey("Undo", "Z", "cmd/ctrl", "undo the last edit"),
    Hotkey("Redo", "Z", "cmd/ctrl+shift", "redo the edit undone"),
    Hotkey("Learn", "L", None, "iterate to convergence (max iterations in the Plan folder)"),
    Hotkey("Toggle cutaway", "C", None, "cut the scene away above a height, or show it whole"),
    Hotkey("Play / pause", "P", None, "play the robot along the path"),
    *(
        Hotkey(f"Click places {t}", str(k), None, f"a click on the scene places: {t}")
        for k, t in enumerate(TOOLS)
    ),
    Hotkey("Click places none (Esc)", "escape", None, "clicks on the scene place nothing"),
)
"""Every hotkey, as listed in the palette (and docs/operator.md)."""


def key_text(h: Hotkey) -> str:
    """How the key reads to a person ("Ctrl+Shift+Z", "L", "Esc")."""
    names = {"cmd/ctrl": "Ctrl", "shift": "Shift", "alt": "Alt", "escape": "Esc"}
    parts = [*(h.modifier.split("+") if h.modifier else ()), h.key]
    return "+".join(names.get(p, p) for p in parts)


class Hotkeys:
    """Registers HOTKEYS as palette commands wired to the app's actions."""

    def __init__(self, host: HotkeyHost, controls) -> None:
        self.host = host
        self.controls = controls
        self._last_cut: float | None = None
        actions: dict[str, Callable[[], object]] = {
            "Undo": host.undo,
            "Redo": host.redo,
            "Learn": lambda: host.learn(int(controls.max_iter.value)),  # checked by GuiInputs
            "Toggle cutaway": self.toggle_cut,
            "Play / pause": host.toggle_play,
            "Click places none (Esc)": lambda: controls.click.choose("none"),
        }
        for t in TOOLS:
            actions[f"Click places {t}"] = partial(controls.click.choose, t)
        self.commands: dict[str, viser.CommandHandle] = {}
        for h in HOTKEYS:
            cmd = host.server.gui.add_command(
                h.label,
                description=h.description,
                hotkey=cast(Any, h.key),
                modifier=cast(Any, h.modifier),
            )
            fn = actions[h.label]
            cmd.on_trigger(host.guard(h.label.lower(), _ignoring_event(fn)))
            self.commands[h.label] = cmd

    def toggle_cut(self) -> float | None:
        """Cut the scene away (at the last cut used, else the scene file's `cut_above`, else
        half its height), or show it whole again; returns the new cut (None: whole)."""
        cut = self.controls.cut
        top = float(cut.max)
        if float(cut.value) < top - 1e-6:
            self._last_cut = float(cut.value)
            cut.value = top  # the slider's own callback redraws (at the top: no cut)
            return None
        scene_cut = getattr(self.host.session.scene, "cut_above", None)
        z = self._last_cut if self._last_cut is not None else scene_cut
        if z is None or not float(cut.min) <= z < top:
            z = (float(cut.min) + top) / 2
        cut.value = round(float(z), 2)
        return float(cut.value)


def _ignoring_event(fn: Callable[[], object]) -> Callable[[Any], object]:
    """A palette trigger's callback: the action takes no event."""
    return lambda event: fn()


def hotkey_help() -> str:
    """The panel's list of hotkeys (markdown)."""
    rows = [f"| {key_text(h)} | {h.description} |" for h in HOTKEYS]
    return "\n".join(["| key | does |", "|---|---|", *rows, "", "Ctrl+K: every command"])


__all__ = ["HOTKEYS", "Hotkey", "Hotkeys", "hotkey_help", "key_text"]
