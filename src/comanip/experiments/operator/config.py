"""The simulated person's parameters: the schema and ranges here, the values and their
reasoning in comanip/config/operator.yaml."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from comanip.core.yaml_config import Section, bounds, check_fields, check_range

CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"
DEFAULT_OPERATOR_CONFIG = CONFIG_DIR / "operator.yaml"
# The parameters that set each method's pace, as `comanip calibrate` fitted them (their
# human ranges and sources: CALIBRATION_CONFIG).
FITTED_OPERATOR_CONFIG = CONFIG_DIR / "operator_fitted.yaml"
CALIBRATION_CONFIG = CONFIG_DIR / "calibration.yaml"


@dataclass(frozen=True)
class OperatorConfig:
    """The person's parameters: the schema and allowed ranges; the values and their
    reasoning are in config/operator.yaml."""

    hand_speed_mps: float = field(metadata=bounds(0.0, 3.0, open_lo=True))
    hand_max_speed_mps: float = field(metadata=bounds(0.0, 5.0, open_lo=True))
    hand_rate_hz: float = field(metadata=bounds(1.0, 1000.0))
    min_movement_s: float = field(metadata=bounds(0.0, 10.0))
    reaction_s: float = field(metadata=bounds(0.0, 5.0))
    correction_deadband_m: float = field(metadata=bounds(0.0, 0.2))
    perception_noise_m: float = field(metadata=bounds(0.0, 0.1))
    carry_slack_m: float = field(metadata=bounds(0.0, 0.5))
    pull_force_n: float = field(metadata=bounds(0.0, 100.0))
    max_pull_n: float = field(metadata=bounds(0.0, 150.0))
    max_push_n: float = field(metadata=bounds(0.0, 150.0))
    push_build_up_n_per_m_s: float = field(metadata=bounds(0.0, 1e5))
    max_aim_offset_m: float = field(metadata=bounds(0.0, 0.5))
    steering_gain: float = field(metadata=bounds(0.0, 10.0))
    correction_gain: float = field(metadata=bounds(0.0, 10.0))
    guide_radius_m: float = field(metadata=bounds(0.0, 1.0))
    reposition_s: float = field(metadata=bounds(0.0, 60.0))
    follow_time_constant_s: float = field(metadata=bounds(0.0, 5.0, open_lo=True))
    carry_lift_m: float = field(metadata=bounds(0.0, 1.0))
    carry_min_height_m: float = field(metadata=bounds(0.0, 2.0))
    carry_height_m: float = field(metadata=bounds(0.0, 2.0))
    obstacle_clearance_m: float = field(metadata=bounds(0.0, 1.0))
    speech_words_per_s: float = field(metadata=bounds(0.0, 10.0, open_lo=True))
    recognition_delay_s: float = field(metadata=bounds(0.0, 10.0))
    decision_s: float = field(metadata=bounds(0.0, 30.0))
    voice_step_m: float = field(metadata=bounds(0.0, 1.0, open_lo=True))
    camera_rate_hz: float = field(metadata=bounds(0.0, 1000.0, open_lo=True))
    camera_latency_s: float = field(metadata=bounds(0.0, 1.0))
    camera_noise_m: float = field(metadata=bounds(0.0, 0.5))
    hybrid_near_m: float = field(metadata=bounds(0.0, 1.0))
    wrist_speed_mps: float = field(metadata=bounds(0.0, 3.0, open_lo=True))
    pull_speed_mps: float = field(metadata=bounds(0.0, 3.0, open_lo=True))
    time_limit_s: float = 180.0  # a trial that has not settled by then fails

    def __post_init__(self) -> None:
        check_fields(self)
        check_range("time_limit_s", self.time_limit_s, 0.0, 3600.0, open_lo=True)


OPERATOR = Section("operator", OperatorConfig, DEFAULT_OPERATOR_CONFIG, FITTED_OPERATOR_CONFIG)


def load_operator_config(path: str | Path | None = None, **overrides: Any) -> OperatorConfig:
    """The packaged config/operator.yaml, the overrides of the YAML at `path` on top, then
    `overrides` (key=value)."""
    return OPERATOR.load_file(path, overrides)


def fit_provenance(path: str | Path = FITTED_OPERATOR_CONFIG) -> dict[str, Any] | None:
    """How the packaged fitted values came about (their file's `calibration:` block: the
    command, seed, date, fitted cells) and the methods they pace; None if not on record."""
    from comanip.core.yaml_config import read_mapping

    data = read_mapping(path, "fitted operator config")
    block = data.get("calibration")
    if not isinstance(block, dict):
        return None
    spec = read_mapping(CALIBRATION_CONFIG, "calibration config").get("parameters") or {}
    fitted = set(data.get("operator") or {})
    methods = [entry["method"] for name, entry in spec.items() if name in fitted]
    keep = ("command", "date", "seed", "cells")
    return {**{k: block[k] for k in keep if k in block}, "methods": methods}
