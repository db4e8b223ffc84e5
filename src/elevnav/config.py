"""Typed configuration: loading and overriding config dataclasses with named errors.

Every config in elevnav is a frozen dataclass (the world's is `elevnav.world.config`, a
training run's `elevnav.train.TrainConfig`). `from_dict` builds one from plain data (JSON,
TOML) and `override` applies `key=value` strings (dotted keys reach nested dataclasses); both
refuse unknown keys and values of the wrong type with an error that names the field.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from typing import Any, TypeVar, cast

__all__ = [
    "ConfigError",
    "check_field",
    "named_preset",
    "from_dict",
    "to_dict",
    "override",
    "parse_value",
    "replace",
]

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names it."""


def check_field(cfg: Any, name: str, ok: bool, why: str) -> None:
    """Raise ConfigError `Type.name = value why` unless `ok`: a config's own field check."""
    if not ok:
        raise ConfigError(f"{type(cfg).__name__}.{name} = {getattr(cfg, name)!r} {why}")


def named_preset(presets: dict[str, T], name: str, what: str, **overrides: Any) -> T:
    """The preset `name` of `presets` with keyword overrides applied; an unknown name raises
    ConfigError `unknown WHAT 'name'; choose one of [...]`."""
    if name not in presets:
        raise ConfigError(f"unknown {what} {name!r}; choose one of {sorted(presets)}")
    return replace(presets[name], **overrides)


def replace(cfg: T, **changes: Any) -> T:
    """`dataclasses.replace` with the same named errors as `from_dict`."""
    return from_dict(type(cfg), changes, base=cfg)


def to_dict(cfg: Any) -> dict[str, Any]:
    """Plain JSON-ready data of a config dataclass (nested ones included)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            value = to_dict(value)
        elif isinstance(value, tuple):
            value = list(value)
        out[f.name] = value
    return out


_HINTS: dict[type, dict[str, Any]] = {}
"""Each config class's resolved field types (`typing.get_type_hints` is slow)."""


def check_types(cfg: Any) -> None:
    """Refuse a config field whose value is not of its annotated type, with a ConfigError
    naming it (an int given for a float becomes that float); nested configs check their own."""
    cls = type(cfg)
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    hints = _HINTS[cls]
    for f in dataclasses.fields(cfg):
        kind = hints[f.name]
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            continue
        value = _coerce(getattr(cfg, f.name), kind, f"{type(cfg).__name__}.{f.name}")
        object.__setattr__(cfg, f.name, value)


def from_dict(cls: type[T], data: dict[str, Any], base: T | None = None, where: str = "") -> T:
    """Build `cls` from `data` (missing fields from `base` or the defaults), checking types."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__} must be a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cast(Any, cls))}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown key {unknown[0]!r} in {where or cls.__name__}; known keys: {sorted(fields)}"
        )
    values: dict[str, Any] = {}
    for name, raw in data.items():
        label = f"{where}.{name}" if where else f"{cls.__name__}.{name}"
        kind: Any = hints[name]
        current = getattr(base, name) if base is not None else None
        if isinstance(kind, type) and dataclasses.is_dataclass(kind):
            values[name] = raw if isinstance(raw, kind) else from_dict(kind, raw, current, label)
        else:
            values[name] = _coerce(raw, kind, label)
    try:
        if base is not None:
            return cast(T, dataclasses.replace(cast(Any, base), **values))
        return cls(**values)
    except TypeError as err:  # a required field is missing
        raise ConfigError(f"{cls.__name__}: {err}") from err


def _coerce(raw: Any, kind: Any, label: str) -> Any:
    origin = typing.get_origin(kind)
    if kind is bool:
        if isinstance(raw, bool):
            return raw
    elif kind is int:
        if isinstance(raw, int) and not isinstance(raw, bool):
            return raw
    elif kind is float:
        if isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw):
            return float(raw)
    elif kind is str:
        if isinstance(raw, str):
            return raw
    elif origin is tuple:
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis and isinstance(raw, (list, tuple)):
            return tuple(_coerce(v, args[0], f"{label}[{i}]") for i, v in enumerate(raw))
        if isinstance(raw, (list, tuple)) and len(raw) == len(args):
            return tuple(_coerce(v, a, f"{label}[{i}]") for i, (v, a) in enumerate(zip(raw, args)))
    elif origin in (typing.Union, types.UnionType):
        args = typing.get_args(kind)
        if raw is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(raw, a, label)
            except ConfigError:
                pass
    else:  # pragma: no cover - a field type this module does not know
        raise ConfigError(f"{label}: unsupported field type {kind}")
    raise ConfigError(f"{label} = {raw!r} is not a valid {getattr(kind, '__name__', kind)}")


def parse_value(text: str) -> Any:
    """The value of an override's right-hand side: JSON if it parses, else the text."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def override(cfg: T, assignments: list[str]) -> T:
    """Apply `key=value` strings (values parsed as JSON, else taken as text); dotted keys
    reach nested dataclasses, e.g. `world.door_width=4`."""
    data: dict[str, Any] = {}
    for item in assignments:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r} must look like key=value")
        value = parse_value(text)
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return from_dict(type(cfg), _merge_nested(cfg, data), base=cfg)


def _merge_nested(cfg: Any, data: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        current = getattr(cfg, key, None)
        if isinstance(value, dict) and dataclasses.is_dataclass(current):
            out[key] = replace(current, **_merge_nested(current, value))
        else:
            out[key] = value
    return out
