"""The scene file validator: what a key may be (`Field`), where an error is (`Context`), and
`validate_value`, which checks one value against its Field.

The keys themselves are declared in hyperguider.scene._schema; this module knows kinds
(float, vec3, table, ...) and constraints, not scene sections. An error names the file, the
key path (``stairs[0].rise``) and what is wrong.
"""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass
from typing import Any

from hyperguider.errors import SceneError, type_name

REQUIRED = object()
"""Marker default: the key must be given."""

MAX_MAGNITUDE = 1e6
"""No number in a scene file may exceed this in magnitude (1000 km: surely a unit mistake)."""

SURVEY_MAGNITUDE = 1e8
"""A scan's `position` may reach this: georeferenced surveys (E57, LAS) sit in national grids
whose northings reach 1e7 m, and the position brings them to the scene's origin."""

MIN_LENGTH = 1e-4
"""Smallest size, length or voxel edge (0.1 mm): below it geometry degenerates."""

UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254, "ft": 0.3048}
"""Unit names a mesh or scan `scale` may be given as: metres per file unit."""

UP_AXES = ("z", "y", "x", "-z", "-y", "-x")
"""The file axis that points up in the world (`up_axis`)."""

_HEX_COLOR = re.compile(r"^#?([0-9a-fA-F]{6})$")
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class Field:
    """One key of a table: its kind, default and constraint."""

    kind: str
    """str | float | int | bool | vec2 | vec3 | scale | length_scale (a scale or a unit name)
    | names (an array of strings) | color | choice | table | tables
    | map (a table of user-named sub-tables, like [terrains.NAME])."""
    default: Any = REQUIRED
    """Value when absent; REQUIRED makes the key mandatory, None makes it optional."""
    check: str | None = None
    """None | "positive" (> 0) | "length" (>= MIN_LENGTH) | "nonneg" (>= 0); applies to every
    number of the value."""
    fields: dict[str, Field] | None = None
    """Sub-keys of a table / of each entry of tables / of each value of a map."""
    choices: tuple[str, ...] = ()
    """Allowed strings of a choice."""
    maximum: float = MAX_MAGNITUDE
    """Largest allowed |number| (keeps geometry finite and loops bounded)."""
    doc: str = ""


@dataclass
class Context:
    """Where the data came from, for error messages."""

    source: str
    """File path (or a caller-given label) that every error message starts with."""

    def error(self, path: str, message: str) -> SceneError:
        where = f"{self.source}: {path}" if path else self.source
        return SceneError(f"{where}: {message}")


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(value: Any) -> str:
    return type_name(value, mapping="a table")


def _number(
    ctx: Context,
    path: str,
    value: Any,
    check: str | None,
    integer: bool,
    maximum: float = MAX_MAGNITUDE,
) -> float | int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        want = "an integer" if integer else "a number"
        raise ctx.error(path, f"must be {want}, got {_type_name(value)} {_describe(value)}")
    if integer and not isinstance(value, int):
        raise ctx.error(path, f"must be an integer, got {_describe(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ctx.error(path, f"must be a finite number, got {value}")
    if abs(value) > maximum:
        raise ctx.error(path, f"must be at most {maximum:g} in magnitude, got {value}")
    if check == "length" and not value >= MIN_LENGTH:
        raise ctx.error(path, f"must be a length of at least {MIN_LENGTH:g} m, got {value}")
    if check == "positive" and not value > 0:
        raise ctx.error(path, f"must be positive (> 0), got {value}")
    if check == "nonneg" and not value >= 0:
        raise ctx.error(path, f"must not be negative, got {value}")
    return int(value) if integer else float(value)


def _vector(
    ctx: Context, path: str, value: Any, n: int, check: str | None, maximum: float = MAX_MAGNITUDE
) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise ctx.error(path, f"must be an array of {n} numbers, got {_describe(value)}")
    return tuple(
        _number(ctx, f"{path}[{i}]", v, check, False, maximum) for i, v in enumerate(value)
    )


def _color(ctx: Context, path: str, value: Any) -> tuple[int, int, int]:
    if isinstance(value, str):
        m = _HEX_COLOR.match(value)
        if not m:
            raise ctx.error(path, f"must be [r, g, b] (0-255) or '#rrggbb', got {value!r}")
        h = m.group(1)
        return (int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16))
    if not isinstance(value, list) or len(value) != 3:
        raise ctx.error(path, f"must be [r, g, b] (0-255) or '#rrggbb', got {_describe(value)}")
    out = []
    for i, v in enumerate(value):
        c = int(_number(ctx, f"{path}[{i}]", v, "nonneg", True))
        if c > 255:
            raise ctx.error(f"{path}[{i}]", f"must be at most 255, got {c}")
        out.append(c)
    return (out[0], out[1], out[2])


def validate_table(ctx: Context, path: str, value: Any, fields: dict[str, Field]) -> dict[str, Any]:
    """A table against its Fields: unknown keys refused (with a near miss), defaults filled."""
    if not isinstance(value, dict):
        raise ctx.error(path, f"must be a table, got {_type_name(value)} {_describe(value)}")
    for key in value:
        if key not in fields:
            near = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            allowed = ", ".join(fields)
            raise ctx.error(_join(path, key), f"unknown key{hint}; allowed here: {allowed}")
    out: dict[str, Any] = {}
    for key, spec in fields.items():
        sub = _join(path, key)
        if key not in value:
            if spec.default is REQUIRED:
                raise ctx.error(sub, "is required but missing")
            out[key] = spec.default
            continue
        out[key] = validate_value(ctx, sub, value[key], spec)
    return out


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def validate_value(ctx: Context, path: str, value: Any, spec: Field) -> Any:
    """Check one value against its Field and return it as plain Python data."""
    kind = spec.kind
    if kind == "str":
        if not isinstance(value, str):
            raise ctx.error(path, f"must be a string, got {_type_name(value)} {_describe(value)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ctx.error(path, f"must be true or false, got {_describe(value)}")
        return value
    if kind in ("float", "int"):
        return _number(ctx, path, value, spec.check, kind == "int", spec.maximum)
    if kind == "vec2":
        return _vector(ctx, path, value, 2, spec.check, spec.maximum)
    if kind == "vec3":
        return _vector(ctx, path, value, 3, spec.check, spec.maximum)
    if kind == "scale":
        # A scalar (uniform) or 3 numbers, one per axis.
        if isinstance(value, list):
            return _vector(ctx, path, value, 3, spec.check)
        v = _number(ctx, path, value, spec.check, False)
        return (v, v, v)
    if kind == "length_scale":
        # A unit name ("in", "ft", ...), a scalar (uniform) or 3 numbers, one per axis.
        if isinstance(value, str):
            if value not in UNITS:
                allowed = ", ".join(repr(u) for u in UNITS)
                raise ctx.error(path, f"unknown unit {value!r}; use a number or one of {allowed}")
            return (UNITS[value],) * 3
        return validate_value(ctx, path, value, Field("scale", check=spec.check))
    if kind == "names":
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise ctx.error(path, f"must be an array of non-empty strings, got {_describe(value)}")
        return tuple(value)
    if kind == "color":
        return _color(ctx, path, value)
    if kind == "choice":
        if not isinstance(value, str) or value not in spec.choices:
            allowed = ", ".join(repr(c) for c in spec.choices)
            raise ctx.error(path, f"must be one of {allowed}, got {_describe(value)}")
        return value
    if kind == "table":
        return validate_table(ctx, path, value, spec.fields or {})
    if kind == "tables":
        if not isinstance(value, list):
            key = path.rsplit(".", 1)[-1]
            raise ctx.error(
                path, f"must be an array of tables (write [[{key}]]), got {_type_name(value)}"
            )
        return [
            validate_table(ctx, f"{path}[{i}]", entry, spec.fields or {})
            for i, entry in enumerate(value)
        ]
    if kind == "map":
        if not isinstance(value, dict):
            raise ctx.error(path, f"must be a table of named tables, got {_type_name(value)}")
        out = {}
        for name, entry in value.items():
            if not _NAME.match(name):
                raise ctx.error(
                    _join(path, name), "names may hold only letters, digits, '_', '-' and '.'"
                )
            out[name] = validate_table(ctx, _join(path, name), entry, spec.fields or {})
        return out
    raise AssertionError(f"unknown field kind {kind!r}")  # a bug in SCHEMA, not in the file
