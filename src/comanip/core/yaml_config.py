"""YAML files into frozen config dataclasses: one loader for every comanip config.

A config dataclass is the schema: its fields' types say what a YAML value is converted to
(nested dataclasses are nested mappings, tuples are lists), its defaults are the only
defaults, and its __post_init__ checks the ranges. A `Section` pairs a dataclass with the
packaged YAML of its reasoned values (each with its source); a section loads as that
file with layers of overrides on top (a user's `--config FILE`, a command's options).
Unknown keys, missing keys and bad values are each a ConfigError that names the key and
what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, Literal, TypeVar, Union, cast, get_args, get_origin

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


def bounds(lo: float, hi: float, *, open_lo: bool = False) -> dict[str, Any]:
    """Field metadata of a number's allowed range: `x: float = field(metadata=bounds(0, 1))`
    declares a required field that check_fields checks."""
    return {"range": (lo, hi, open_lo)}


def check_fields(obj: Any, prefix: str = "") -> None:
    """check_range on every field whose metadata has `bounds`."""
    for f in dataclasses.fields(obj):
        if "range" in f.metadata:
            lo, hi, open_lo = f.metadata["range"]
            check_range(prefix + f.name, getattr(obj, f.name), lo, hi, open_lo=open_lo)


def read_mapping(path: str | pathlib.Path, what: str) -> dict[str, Any]:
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
    return dict(data)


def merged(base: Mapping[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    """`base` with `layer` on top; nested mappings merge key by key."""
    out = dict(base)
    for key, value in layer.items():
        below = out.get(key)
        if isinstance(value, Mapping) and isinstance(below, Mapping):
            out[key] = merged(below, value)
        else:
            out[key] = value
    return out


def _number(key: str, value: Any) -> float:
    if isinstance(value, str):
        # PyYAML reads 2e8 (no dot, unsigned exponent) as a string: accept what float() reads.
        try:
            return float(value)
        except ValueError:
            raise _fail(key, "a number", value) from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(key, "a number", value)
    return float(value)


def _sequence(key: str, tp: Any, value: Any, what: str) -> tuple[Any, ...]:
    args = get_args(tp)
    variable = len(args) == 2 and args[1] is Ellipsis
    kinds = [args[0]] if variable else list(args)
    numbers = all(k is float for k in kinds)
    items = "numbers" if numbers else "items"
    if not isinstance(value, list | tuple):
        what = f"a list of {items}" if variable else f"a list of {len(args)} {items}"
        raise _fail(key, what, value)
    if not variable and len(value) != len(args):
        raise _fail(key, f"a list of {len(args)} {items}", value)
    return tuple(coerce(f"{key}[{i}]", kinds[0] if variable else kinds[i], v, what)
                 for i, v in enumerate(value))


def coerce(key: str, tp: Any, value: Any, what: str = "") -> Any:
    """A YAML value converted to the field type `tp`, or a ConfigError naming the key."""
    origin = get_origin(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise _fail(key, "a mapping", value)
        return from_mapping(tp, value, what, f"{key}.")
    if origin is Literal:
        allowed = list(get_args(tp))
        if value not in allowed:
            raise _fail(key, f"one of {allowed}", value)
        return value
    if origin in (Union, types.UnionType):
        options = [a for a in get_args(tp) if a is not type(None)]
        if value is None and len(options) < len(get_args(tp)):
            return None
        if len(options) != 1:
            raise TypeError(f"no YAML conversion for {key}")  # a programming error
        return coerce(key, options[0], value, what)
    if origin is tuple:
        return _sequence(key, tp, value, what)
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(key, "true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(key, "an integer", value)
        return value
    if tp is float:
        return _number(key, value)
    if tp is str:
        if not isinstance(value, str):
            raise _fail(key, "a string", value)
        return value
    raise TypeError(f"no YAML conversion for {key}")  # a programming error, not a config one


def _required(f: dataclasses.Field[Any]) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def from_mapping(cls: type[C], data: Mapping[str, Any], what: str = "",
                 prefix: str = "") -> C:
    """Build dataclass `cls` from a mapping: unknown keys and missing required keys are
    errors, keys with a default may be left out (`what`: 'safety ', for 'unknown safety
    key(s)')."""
    fields = dataclasses.fields(cast(Any, cls))
    names = [f.name for f in fields]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"unknown {what}key(s) {[prefix + k for k in unknown]}; "
                          f"allowed: {[prefix + n for n in names]}")
    missing = [f.name for f in fields if _required(f) and f.name not in data]
    if missing:
        raise ConfigError(f"missing {what}key(s) {[prefix + k for k in missing]}")
    hints = typing.get_type_hints(cls)
    return cls(**{k: coerce(prefix + k, hints[k], v, what) for k, v in data.items()})


def to_mapping(config: Any) -> dict[str, Any]:
    """A config dataclass as plain YAML / JSON data (tuples as lists); from_mapping
    rebuilds the same config from it."""
    def plain(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [plain(v) for v in value]
        return value

    return cast(dict[str, Any], plain(dataclasses.asdict(config)))


@dataclass(frozen=True)
class Section(Generic[C]):
    """One config section: its dataclass and the packaged YAML of its reasoned values."""

    name: str  # the section's key in a file of overrides, e.g. "operator"
    cls: type[C]
    path: pathlib.Path
    # A packaged file of overrides by section (`--config`'s format) whose `name` section
    # goes on top of `path`: values a command fitted (comanip calibrate's output).
    fitted: pathlib.Path | None = None

    def packaged(self) -> dict[str, Any]:
        """The packaged values: `path`, then the fitted file's section."""
        data = read_mapping(self.path, f"{self.name} config")
        if self.fitted is not None:
            layer = read_mapping(self.fitted, f"fitted {self.name} config").get(self.name)
            if not isinstance(layer, Mapping):
                raise ConfigError(f"fitted {self.name} config {self.fitted} lacks the "
                                  f"mapping `{self.name}:`")
            data = merged(data, layer)
        return data

    def load(self, *layers: Mapping[str, Any]) -> C:
        """The packaged values with each layer of overrides on top, validated."""
        data = self.packaged()
        for layer in layers:
            data = merged(data, layer)
        return from_mapping(self.cls, data, f"{self.name} ")

    def load_file(self, path: str | pathlib.Path | None = None,
                  overrides: Mapping[str, Any] | None = None) -> C:
        """The packaged values, then a YAML file of overrides for this section alone (its
        keys at the top), then `overrides`."""
        layers = [read_mapping(path, f"{self.name} config")] if path is not None else []
        return self.load(*layers, overrides or {})

    def rebuild(self, data: Mapping[str, Any]) -> C:
        """The config from a complete mapping (to_mapping's, as recorded), packaged file
        unread."""
        return from_mapping(self.cls, data, f"{self.name} ")


def read_overrides(path: str | pathlib.Path, sections: Iterable[str],
                   ignored: Iterable[str] = ()) -> dict[str, dict[str, Any]]:
    """A YAML file of overrides by section (`operator: {reaction_s: 0.4}`); an unknown
    section, or one that is not a mapping, is a ConfigError naming it; `ignored` keys
    (notes that configure nothing) are read past."""
    allowed = sorted(sections)
    data = read_mapping(path, "config")
    for key in ignored:
        data.pop(key, None)
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise ConfigError(f"{path}: unknown config section(s) {unknown}; allowed: {allowed}")
    out: dict[str, dict[str, Any]] = {}
    for name, layer in data.items():
        if layer is None:
            layer = {}
        if not isinstance(layer, Mapping):
            raise ConfigError(f"{path}: section `{name}` must be a mapping of keys, got "
                              f"{layer!r}")
        out[name] = dict(layer)
    return out


def load_section(section: Section[C], *layers: Mapping[str, Any], source: str = "") -> C:
    """section.load(*layers), a ConfigError naming the source and the section."""
    try:
        return section.load(*layers)
    except ConfigError as exc:
        where = f"{source}: " if source else ""
        raise ConfigError(f"{where}{section.name}: {exc}") from None
