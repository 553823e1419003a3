"""YAML files into frozen config dataclasses: one loader for every comanip config.

A dataclass's defaults are the schema: a YAML value is converted to the type of the field's
default (nested dataclasses are nested mappings, tuples are lists), unknown keys are errors,
missing keys keep their defaults, and each dataclass's __post_init__ checks the ranges.
Every error is a ConfigError naming the key.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from collections.abc import Mapping
from typing import Any, TypeVar, cast

import yaml

from comanip.errors import ConfigError

C = TypeVar("C")


def _fail(key: str, allowed: str, value: object) -> ConfigError:
    return ConfigError(f"`{key}` must be {allowed}, got {value!r}")


def check_range(key: str, value: float, lo: float, hi: float, *, open_lo: bool = False) -> None:
    """A finite number in [lo, hi] (or (lo, hi]), else a ConfigError naming the key."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > lo if open_lo else value >= lo) and value <= hi
    if not ok:
        raise _fail(key, f"in {'(' if open_lo else '['}{lo:g}, {hi:g}]", value)


def read_mapping(path: str | pathlib.Path, what: str) -> Mapping[str, Any]:
    """The top-level mapping of a YAML file (`what`: 'safety config', for the messages)."""
    p = pathlib.Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {p}: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} {p} is not valid YAML: {exc}") from exc
    if not isinstance(data, Mapping):
        raise ConfigError(f"{what} {p} must be a mapping, got {type(data).__name__}")
    return data


def coerce(key: str, default: Any, value: Any, what: str = "") -> Any:
    """A YAML value converted to the type of the field's default, or a ConfigError."""
    if dataclasses.is_dataclass(default):
        if not isinstance(value, Mapping):
            raise _fail(key, "a mapping", value)
        return from_mapping(type(default), value, what, f"{key}.")
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise _fail(key, "true or false", value)
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, "an integer", value)
        return value
    if isinstance(default, float):
        if isinstance(value, str):
            # PyYAML reads 2e8 (no dot, unsigned exponent) as a string: accept what float() reads.
            try:
                return float(value)
            except ValueError:
                raise _fail(key, "a number", value) from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _fail(key, "a number", value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise _fail(key, "a string", value)
        return value
    if isinstance(default, tuple):
        numbers = all(isinstance(d, float) for d in default)
        if not isinstance(value, list | tuple):
            raise _fail(key, f"a list like {list(default)}", value)
        if default and len(value) != len(default):
            raise _fail(key, f"a list of {len(default)} {'numbers' if numbers else 'items'}",
                        value)
        return tuple(coerce(f"{key}[{i}]", default[i if len(default) > i else 0], v, what)
                     for i, v in enumerate(value))
    raise TypeError(f"no YAML conversion for {key}")  # a programming error, not a config one


def from_mapping(cls: type[C], data: Mapping[str, Any], what: str = "",
                 prefix: str = "") -> C:
    """Build dataclass `cls` from a mapping; unknown keys are errors, missing keys keep
    defaults (`what`: 'safety ', for 'unknown safety key(s)')."""
    defaults = cls()
    names = [f.name for f in dataclasses.fields(cast(Any, cls))]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"unknown {what}key(s) {[prefix + k for k in unknown]}; "
                          f"allowed: {[prefix + n for n in names]}")
    return cls(**{k: coerce(prefix + k, getattr(defaults, k), v, what) for k, v in data.items()})
