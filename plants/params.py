"""Parameters declared as data: typed dataclass fields with constraints, validated at the door.

A field declares its unit and constraint once (``param(10.0, "kg", Interval(0, None))``);
``from_mapping`` builds the dataclass from a config mapping and raises ``ConfigError``
naming the key, the value given, what would be right and the nearest valid key.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


class ConfigError(ValueError):
    """A config value or key that is not valid; the message says what would be."""


@dataclass(frozen=True)
class Interval:
    """Real numbers between ``low`` and ``high`` (None = unbounded)."""

    low: float | None = None
    high: float | None = None
    closed: str = "both"  # "both", "left", "right" or "neither"

    def __contains__(self, value: float) -> bool:
        if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value):
            return False
        lo_ok = self.low is None or value > self.low or (value == self.low and self.closed in ("both", "left"))
        hi_ok = self.high is None or value < self.high or (value == self.high and self.closed in ("both", "right"))
        return lo_ok and hi_ok

    def __str__(self) -> str:
        left = "[" if self.closed in ("both", "left") and self.low is not None else "("
        right = "]" if self.closed in ("both", "right") and self.high is not None else ")"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return f"a number in {left}{lo}, {hi}{right}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values."""

    values: tuple[Any, ...]

    def __contains__(self, value: Any) -> bool:
        return value in self.values

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(v) for v in self.values)


def param(default: Any, unit: str = "", check: Interval | Options | None = None, doc: str = ""):
    """A dataclass field with its unit, constraint and one-line meaning."""
    meta = {"unit": unit, "check": check, "doc": doc}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return field(default=default, metadata=meta)


def _type_ok(value: Any, tp: Any) -> bool:
    origin = typing.get_origin(tp)
    if tp is Any:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in typing.get_args(tp))
    if tp is type(None):
        return value is None
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is bool:
        return isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    if origin in (list, tuple, Sequence) or tp in (list, tuple):
        if not isinstance(value, Sequence) or isinstance(value, str):
            return False
        args = typing.get_args(tp)
        return not args or all(_type_ok(v, args[0]) for v in value)
    if origin in (dict, Mapping) or tp is dict:
        return isinstance(value, Mapping)
    if dataclasses.is_dataclass(tp):
        return isinstance(value, Mapping)
    return isinstance(value, tp) if isinstance(tp, type) else True


def _as_declared(value: Any, tp: Any) -> Any:
    """An int given for a float field (``-90`` on the command line, ``-90.0`` in a YAML) as a float, in lists
    too: the same config then gives the same artifact key however its numbers were written."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _as_declared(value, args[0]) if len(args) == 1 else value
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if typing.get_origin(tp) in (list, tuple, Sequence) and isinstance(value, Sequence) and not isinstance(value, str):
        args = typing.get_args(tp)
        return [_as_declared(v, args[0]) for v in value] if args else list(value)
    return value


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def from_mapping(cls: type, data: Mapping[str, Any], path: str) -> Any:
    """Build dataclass ``cls`` from ``data``; ``path`` names the config node in errors as an override would write it
    ("" for the root: its keys are named bare, 'evaluation.n_steps')."""

    def dotted(name):
        return f"{path}.{name}" if path else str(name)

    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or 'the config'} must be a mapping of {cls.__name__} fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in fields:
            near = difflib.get_close_matches(str(key), list(fields), n=1)
            hint = f" Did you mean '{dotted(near[0])}'?" if near else ""
            raise ConfigError(
                f"Unknown key '{dotted(key)}' (value {data[key]!r}). "
                f"Allowed keys of {path or 'the config'}: {', '.join(fields)}.{hint}"
            )
    kwargs = {}
    for name, f in fields.items():
        key = dotted(name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"Missing key '{key}': {f.metadata.get('doc') or _type_name(hints[name])}")
            continue
        value, tp = data[name], hints[name]
        nested = [a for a in (typing.get_args(tp) or (tp,)) if dataclasses.is_dataclass(a)]
        if nested and isinstance(value, Mapping):
            kwargs[name] = from_mapping(nested[0], value, key)
            continue
        if not _type_ok(value, tp):
            raise ConfigError(f"'{key}' must be {_type_name(tp)}, got {value!r} ({type(value).__name__})")
        check = f.metadata.get("check")
        items = value if isinstance(value, Sequence) and not isinstance(value, str) else [value]
        if check is not None and value is not None:
            for item in items:
                if item not in check:
                    near = ""
                    if isinstance(check, Options) and isinstance(item, str):
                        m = difflib.get_close_matches(item, [str(v) for v in check.values], n=1)
                        near = f" Did you mean {m[0]!r}?" if m else ""
                    unit = f" {f.metadata['unit']}" if f.metadata.get("unit") else ""
                    raise ConfigError(f"'{key}' must be {check}{unit}, got {item!r}.{near}")
        value = _as_declared(value, tp)
        kwargs[name] = list(value) if isinstance(value, Sequence) and not isinstance(value, str) else value
    return cls(**kwargs)


def describe(cls: type) -> list[tuple[str, Any, str, str, str]]:
    """(name, default, unit, constraint, meaning) for each field: for docs and reports."""
    rows = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        rows.append(
            (f.name, default, f.metadata.get("unit", ""), str(f.metadata.get("check") or ""), f.metadata.get("doc", ""))
        )
    return rows
