"""Typed GUI inputs: every value a client sends for a GUI element is checked here, against what
the server offered, before viser applies it or any callback sees it.

viser applies a client's `GuiUpdateMessage` as it comes: any property of the element (not only
its value), a dropdown value that is not among the options, a number outside min..max, NaN.
So `GuiInputs` takes viser's handler for that message and puts one check in front of it; the
panel creates its elements through `GuiInputs` (dropdown, number, slider, vector3, checkbox,
button, button group), each registered with its rule:

- only `value` may change (a client cannot rewrite options, min, max, labels, callbacks);
- dropdown and button group: the value must be one of the options the server set;
- number, slider: a finite number within the element's min..max (whole for integer ones);
- vector3: finite numbers, each within its min..max;
- checkbox: a boolean; button: `True`; upload button: never (files come as transfers).

A refused message changes nothing: the element keeps its value, the client that sent it is sent
the value back, and one log line (the value truncated to 120 characters) is written, at most
`LINES_PER_WINDOW` per client every `WINDOW_S` seconds (then one line saying how many were
not logged). Elements not created here pass through unchecked (none are, in the app's panel).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import viser
from viser import _messages

log = logging.getLogger(__name__)

LINES_PER_WINDOW = 5
WINDOW_S = 10.0
_SHOWN = 120


def short(value: Any, n: int = _SHOWN) -> str:
    """`repr(value)` cut to `n` characters (a 5 MB string logs as 120 of them)."""
    if isinstance(value, str | bytes) and len(value) > n:
        value = value[: n + 1]
    text = repr(value)
    return text if len(text) <= n else text[: n - 1] + f"… ({type(value).__name__})"


@dataclass(frozen=True)
class Rule:
    """How one element's value is checked: `check(handle, value)` returns the value to apply
    (cast) or raises ValueError with the reason."""

    what: str
    check: Callable[[Any, Any], Any]


def _choice(handle, value):
    options = tuple(handle.options)
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"not one of the {len(options)} options offered")
    return value


def _finite(value, what: str = "value") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{what} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{what} is not finite")
    return v


def _in_range(v: float, lo, hi, what: str = "value") -> float:
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError(f"{what} {v:g} is outside {lo}..{hi}")
    return v


def _number(handle, value):
    v = _in_range(_finite(value), handle.min, handle.max)
    if isinstance(handle.value, int):
        if v != int(v):
            raise ValueError(f"{v:g} is not a whole number")
        return int(v)
    return v


def _vector(handle, value):
    if not isinstance(value, list | tuple) or len(value) != len(handle.value):
        raise ValueError(f"not {len(handle.value)} numbers")
    lo = handle.min or (None,) * len(value)
    hi = handle.max or (None,) * len(value)
    return tuple(
        _in_range(_finite(v, f"component {i}"), lo[i], hi[i], f"component {i}")
        for i, v in enumerate(value)
    )


def _boolean(handle, value):
    if not isinstance(value, bool):
        raise ValueError("not a boolean")
    return value


def _never(handle, value):
    raise ValueError("an upload comes as a file transfer, never as a value")


def _pressed(handle, value):
    if value is not True:
        raise ValueError("a button sends true")
    return value


class GuiInputs:
    """Creates the panel's GUI elements and checks every client update to them (see above)."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.gui = server.gui
        self.refused = 0
        """Client updates refused so far (tests read it)."""
        self._rules: dict[str, tuple[Rule, Any]] = {}
        self._lock = threading.Lock()
        self._windows: dict[int, list[float]] = {}  # client id → [window start, lines, dropped]
        ws = server._websock_server
        self._apply = self.gui._handle_gui_updates
        ws.unregister_handler(_messages.GuiUpdateMessage, self._apply)
        ws.register_handler(_messages.GuiUpdateMessage, self._on_update)

    # ------------------------------------------------------------------ elements
    def _add(self, handle, what: str, check) -> Any:
        with self._lock:
            self._rules[handle._impl.uuid] = (Rule(what, check), handle)
        return handle

    def dropdown(self, label: str, options: Sequence[str], initial: str | None = None):
        h = self.gui.add_dropdown(label, tuple(options), initial_value=initial)
        return self._add(h, f"dropdown {label!r}", _choice)

    def number(self, label: str, initial: float, *, min: float, max: float, step: float):
        h = self.gui.add_number(label, initial, min=min, max=max, step=step)
        return self._add(h, f"number {label!r}", _number)

    def slider(self, label: str, *, min: float, max: float, step: float, initial: float):
        h = self.gui.add_slider(label, min=min, max=max, step=step, initial_value=initial)
        return self._add(h, f"slider {label!r}", _number)

    def vector3(self, label: str, initial, *, min, max, step: float):
        h = self.gui.add_vector3(label, initial, min=min, max=max, step=step)
        return self._add(h, f"vector {label!r}", _vector)

    def checkbox(self, label: str, initial: bool):
        return self._add(self.gui.add_checkbox(label, initial), f"checkbox {label!r}", _boolean)

    def button(self, label: str, **kw):
        return self._add(self.gui.add_button(label, **kw), f"button {label!r}", _pressed)

    def upload_button(self, label: str, **kw):
        """An upload button: files come through viser's file transfer (checked in
        `_upload.py`); a client's direct value update to it is always refused."""
        h = self.gui.add_upload_button(label, **kw)
        return self._add(h, f"upload {label!r}", _never)

    def button_group(self, label: str, options: Sequence[str]):
        h = self.gui.add_button_group(label, tuple(options))
        return self._add(h, f"buttons {label!r}", _choice)

    # ------------------------------------------------------------------ the check
    async def _on_update(self, client_id: int, message: _messages.GuiUpdateMessage) -> None:
        with self._lock:
            entry = self._rules.get(message.uuid)
        if entry is None:
            await self._apply(client_id, message)
            return
        rule, handle = entry
        updates = message.updates if isinstance(message.updates, dict) else {}
        try:
            if set(updates) != {"value"}:
                keys = short(sorted(map(str, updates)))
                raise ValueError(f"only the value may change, got {keys}")
            value = rule.check(handle, updates["value"])
        except ValueError as exc:
            self._refuse(client_id, rule, handle, updates.get("value"), str(exc))
            return
        await self._apply(client_id, _messages.GuiUpdateMessage(message.uuid, {"value": value}))

    def _refuse(self, client_id: int, rule: Rule, handle, value: Any, why: str) -> None:
        self.refused += 1
        line = self._may_log(client_id)
        if line is not None:
            who, shown = client_id, short(value)
            log.warning("refused client %s's %s value %s: %s%s", who, rule.what, shown, why, line)
        client = self.server.get_clients().get(client_id)
        if client is not None and not handle._impl.is_button:
            try:  # put the client's widget back to the value the server holds
                client._websock_connection.queue_message(
                    _messages.GuiUpdateMessage(handle._impl.uuid, {"value": handle.value})
                )
            except Exception:  # a client that just left
                log.debug("could not reset a refused widget", exc_info=True)

    def _may_log(self, client_id: int) -> str | None:
        """'' (or a note of lines left out) when a line may be written now; None when not."""
        now = time.monotonic()
        with self._lock:
            w = self._windows.setdefault(client_id, [now, 0, 0])
            if now - w[0] >= WINDOW_S:
                dropped = int(w[2])
                w[:] = [now, 0, 0]
                if dropped:
                    w[1] += 1
                    return f" ({dropped} more refused in the last {WINDOW_S:g} s, not logged)"
            if w[1] < LINES_PER_WINDOW:
                w[1] += 1
                return ""
            w[2] += 1
            return None


__all__ = ["GuiInputs", "short"]
