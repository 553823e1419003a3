"""A short soak (property-based, seeded): random command sequences and random faults on the
robot-only world raise nothing, violate no limit, and every fault is counted."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from comanip.experiments.soak import COMMANDS, FAULTS, Episode, episodes

DURATION_S = 8.0


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(episodes(DURATION_S))
def test_random_commands_and_faults_violate_no_limit(
        episode: tuple[list[tuple[float, str]], list[tuple[float, str, float]]]) -> None:
    commands, faults = episode
    report = Episode(commands, faults).run(DURATION_S)
    assert report.violations == []
    assert report.peak_torque_step_nm <= 1.0 + 1e-9  # Franka's 1000 Nm/s
    assert report.peak_torque_ratio <= 1.0
    assert report.peak_joint_speed_ratio <= 1.0
    assert report.min_joint_margin_rad > 0.0
    assert report.max_box_depth_m <= 0.03


def test_the_soak_draws_from_every_command_and_fault() -> None:
    assert len(COMMANDS) == 24 and len(FAULTS) == 8
    report = Episode([(0.1, "move up 5 cm")], [(0.5, "torque_nan", 1.0),
                                               (1.0, "stale_commands", 0.5)]).run(1.6)
    assert report.counts["nonfinite_torque"] == 1 and report.counts["nonfinite"] == 1
    assert report.counts["commands"] == 1
    assert report.violations == []
