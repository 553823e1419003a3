"""The safety layer: limits, watchdogs, speed and separation monitoring, force guard."""

from comanip.control.safety.config import SafetyConfig, load_safety_config
from comanip.control.safety.layer import Intervention, SafetyLayer, Watchdog
from comanip.control.safety.ssm import (
    SpeedSeparationMonitor,
    allowed_speed_mps,
    protective_separation_m,
    static_separation_m,
)

__all__ = [
    "Intervention",
    "SafetyConfig",
    "SafetyLayer",
    "SpeedSeparationMonitor",
    "Watchdog",
    "allowed_speed_mps",
    "load_safety_config",
    "protective_separation_m",
    "static_separation_m",
]
