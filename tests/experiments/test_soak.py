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


def test_a_wrist_joint_driven_past_its_speed_limit_is_held_below_it() -> None:
    # Found by the hour-long soak (episode 71): "move backward" during wrist following after
    # a wrist jump spun a joint to 1.13x its limit while the brake only damped the excess
    # against the controller's clamped torque; now that torque goes above the limit.
    commands = [(0.753, "resist less"), (1.320, "activate compliance controller"),
                (5.323, "follow my hand"), (5.373, "go slower"), (6.095, "move left"),
                (6.658, "close the gripper"), (6.785, "move backward 10 cm"),
                (7.597, "resist less")]
    faults = [(2.818, "wrist_jump", 0.366), (9.953, "wrist_dropout", 0.034),
              (10.0, "push", 0.300)]
    report = Episode(commands, faults, seed=70).run(10.0)
    assert report.violations == []
    assert 0.8 < report.peak_joint_speed_ratio <= 1.0  # braked from 0.8 on, held below 1


def test_a_joint_pulled_along_by_the_others_is_tapered_below_its_limit() -> None:
    # Soak episode 77: cutting the accelerating torque only at the limit overshot (1.01x),
    # the rate limit needing ticks to take it away; it now tapers from 0.7 of the limit.
    commands = [(0.753, "resist less"), (1.320, "activate compliance controller"),
                (5.323, "follow my hand"), (5.373, "resist less"), (6.095, "move left"),
                (6.785, "move backward 10 cm"), (7.597, "resist less"),
                (9.953, "close the gripper")]
    faults = [(2.818, "wrist_dropout", 0.366), (7.597, "push", 0.300),
              (9.953, "wrist_dropout", 0.034)]
    report = Episode(commands, faults, seed=76).run(10.0)
    assert report.violations == []
    assert report.peak_joint_speed_ratio <= 1.0
