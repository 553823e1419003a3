"""A trial's effective configuration: the operator, workcell and safety sections, layered.

Each section is its packaged YAML of reasoned values (comanip/config/SECTION.yaml), a
user's file of overrides on top (`--config FILE`: `operator: {reaction_s: 0.4}`, any
section), then the command's own options (the scene, --ply-timestep). The effective
config is recorded (results.json's run, an MCAP recording's metadata) as `to_json`, from
which `from_json` rebuilds it without reading the packaged files.
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any, cast

from comanip.control.safety.config import SAFETY, SafetyConfig
from comanip.core.yaml_config import Section, load_section, read_overrides, to_mapping
from comanip.errors import ConfigError
from comanip.experiments.operator.config import OPERATOR, OperatorConfig
from comanip.sim.workcell.config import Scene, WorkcellConfig
from comanip.sim.workcell.loader import WORKCELL, workcell_overrides

SECTIONS: dict[str, Section[Any]] = {s.name: s for s in (OPERATOR, WORKCELL, SAFETY)}
# `comanip calibrate`'s output says how its values were fitted under this key; a --config
# file may carry it, and it configures nothing.
PROVENANCE = "calibration"
Overrides = Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class TrialConfig:
    """Everything configurable in a trial, one field per section of SECTIONS."""

    operator: OperatorConfig
    workcell: WorkcellConfig
    safety: SafetyConfig

    def to_json(self) -> dict[str, Any]:
        """Section -> its complete mapping (YAML / JSON data)."""
        return {f.name: to_mapping(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrialConfig:
        """The config `to_json` recorded."""
        unknown = sorted(set(data) - set(SECTIONS))
        if unknown:
            raise ConfigError(f"unknown config section(s) {unknown}; allowed: "
                              f"{sorted(SECTIONS)}")
        try:
            return cls(**{name: SECTIONS[name].rebuild(data[name]) for name in SECTIONS})
        except KeyError as exc:
            raise ConfigError(f"the recorded config lacks section {exc}") from None

    def for_scene(self, scene: str) -> TrialConfig:
        """The same config in another scene."""
        return replace(self, workcell=replace(self.workcell, scene=cast(Scene, scene)))


def read_config_file(path: str | pathlib.Path) -> dict[str, dict[str, Any]]:
    """A YAML file of overrides by section, checked whole (every section loads with it) so
    that a bad key stops a command before it runs; ConfigErrors name the file, section and
    key."""
    overrides = read_overrides(path, SECTIONS, ignored=(PROVENANCE,))
    if "scene" in overrides.get("workcell", {}):
        raise ConfigError(f"{path}: workcell: `scene` is chosen per trial (--scene, "
                          "--scenes), not in a config file")
    for name, layer in overrides.items():
        load_section(SECTIONS[name], layer, source=str(path))
    return overrides


def trial_config(scene: str | None = None, overrides: Overrides | None = None,
                 ply_timestep: float | None = None, source: str = "") -> TrialConfig:
    """The packaged sections, `overrides` (by section) on top, then the trial's scene and
    the co-simulation's ply period (physics.ply_timestep)."""
    layers = dict(overrides or {})
    unknown = sorted(set(layers) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"unknown config section(s) {unknown}; allowed: {sorted(SECTIONS)}")
    own = {"workcell": workcell_overrides(scene, ply_timestep)}
    return TrialConfig(**{name: load_section(section, layers.get(name, {}),
                                             own.get(name, {}), source=source)
                          for name, section in SECTIONS.items()})
