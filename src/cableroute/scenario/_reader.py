"""The scenario-file reader's value checks: one-line errors naming the file and the key."""

from __future__ import annotations

import difflib
import json
import math
from typing import Any

from cableroute.core.errors import ScenarioError


def _show(value: Any) -> str:
    """A short, TOML-like rendering of a value for error messages."""

    def render(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, int | float):
            return repr(v)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(render(x) for x in v) + "]"
        if isinstance(v, dict):
            keys = [k if str(k).isidentifier() else json.dumps(str(k)) for k in list(v)[:4]]
            return "a table {" + ", ".join(keys) + (", ...}" if len(v) > 4 else "}")
        return repr(v)

    text = " ".join(render(value).splitlines())  # an error message stays one line
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _is_finite(v: int | float) -> bool:
    """``math.isfinite`` that calls an integer beyond the float range (``10**400``) not finite
    instead of raising OverflowError."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


class _Reader:
    """Type-checked access to the parsed TOML with one-line errors naming file and key."""

    def __init__(self, label: str):
        self.label = label

    def error(self, key: str, msg: str) -> ScenarioError:
        text = f"{self.label}: {key}: {msg}" if key else f"{self.label}: {msg}"
        return ScenarioError(text.replace("\r", "\\r").replace("\n", "\\n"))

    def table(
        self, value: Any, key: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {_show(value)}")
        prefix = f"{key}." if key else ""
        for k in value:
            if k not in allowed:
                close = difflib.get_close_matches(k, allowed, n=1, cutoff=0.6)
                hint = (
                    f'did you mean "{close[0]}"?'
                    if close
                    else "expected one of: " + ", ".join(allowed)
                )
                raise self.error(f"{prefix}{k}", f"unknown key; {hint}")
        for k in required:
            if k not in value:
                raise self.error(f"{prefix}{k}", "missing required key")
        return value

    def number(self, value: Any, key: str) -> float:
        if not _is_number(value):
            raise self.error(key, f"expected a number, got {_show(value)}")
        if not _is_finite(value):
            raise self.error(key, f"expected a finite number, got {_show(value)}")
        return float(value)

    def integer(self, value: Any, key: str) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.error(key, f"expected an integer, got {_show(value)}")
        return int(value)

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {_show(value)}")
        return value

    def string(self, value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {_show(value)}")
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1, cutoff=0.6)
            hint = f' (did you mean "{close[0]}"?)' if close else ""
            raise self.error(
                key,
                f"unknown value {_show(value)}; expected "
                + " or ".join(f'"{c}"' for c in choices)
                + hint,
            )
        return value

    def vector(self, value: Any, key: str, n: int, what: str) -> tuple[float, ...]:
        ok = isinstance(value, list) and len(value) == n and all(_is_number(v) for v in value)
        if not ok:
            raise self.error(key, f"expected {what} numbers, got {_show(value)}")
        if not all(_is_finite(v) for v in value):
            raise self.error(key, f"expected {what} finite numbers, got {_show(value)}")
        return tuple(float(v) for v in value)

    def angle(self, tab: dict[str, Any], key: str, name: str, default: float) -> float:
        """Read ``name`` (rad) or ``name_deg`` (degrees) from ``tab``; not both."""
        deg = f"{name}_deg"
        if name in tab and deg in tab:
            raise self.error(f"{key}.{deg}", f'give "{name}" (rad) or "{deg}", not both')
        if name in tab:
            return self.number(tab[name], f"{key}.{name}")
        if deg in tab:
            return math.radians(self.number(tab[deg], f"{key}.{deg}"))
        return default
