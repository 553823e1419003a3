"""The simulated operator's parts, and one whole trial through the real physics."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from comanip.cli import main
from comanip.errors import ConfigError
from comanip.experiments.operator.config import load_operator_config
from comanip.experiments.operator.methods import STRATEGIES, voice_step
from comanip.experiments.operator.path import MinJerkPath
from comanip.experiments.runner import ExperimentError, trial_specs
from comanip.experiments.trial import TrialError, run_trial


def test_packaged_operator_config_loads_and_validates(tmp_path: Path) -> None:
    cfg = load_operator_config()
    assert cfg.hand_speed_mps == 0.2 and cfg.time_limit_s == 180.0  # the YAML's, the default
    with pytest.raises(ConfigError, match=r"`hand_speed_mps` must be in \(0, 3\], got -1.0"):
        load_operator_config(hand_speed_mps=-1.0)
    bad = tmp_path / "op.yaml"
    bad.write_text("walking_speed: 2\n")
    with pytest.raises(ConfigError, match=r"unknown operator key\(s\) \['walking_speed'\]; "
                       r"allowed: \['hand_speed_mps', "):
        load_operator_config(bad)
    bad.write_text("reaction_s: 0.4\n")  # a file of overrides: the rest stays packaged
    assert load_operator_config(bad) == dataclasses.replace(cfg, reaction_s=0.4)


def test_min_jerk_path_ends_at_rest_on_the_polyline() -> None:
    path = MinJerkPath([np.zeros(3), np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0])], 2.0, 4.0)
    np.testing.assert_allclose(path.at(0.0), [0, 0, 0])
    np.testing.assert_allclose(path.at(6.0), [1, 1, 0])
    np.testing.assert_allclose(path.at(4.0), [1, 0, 0], atol=1e-12)  # half time, half length
    dt = 1e-3
    v_end = np.linalg.norm(path.at(6.0) - path.at(6.0 - dt)) / dt
    assert v_end < 1e-3


def test_voice_step_largest_error_first_in_10_cm_steps() -> None:
    cfg = load_operator_config()
    assert voice_step(np.array([0.05, 0.30, -0.02]), cfg, 0.012) == "move left"
    assert voice_step(np.array([-0.07, 0.01, 0.0]), cfg, 0.012) == "move backward 7 centimeters"
    assert voice_step(np.array([0.0, 0.0, 0.2]), cfg, 0.012) == "move up"
    assert voice_step(np.array([0.005, -0.008, 0.0]), cfg, 0.012) is None


def test_trial_specs_and_errors() -> None:
    specs = trial_specs(["voice", "wrist"], ["obstacle"], 3, seed=4)
    assert len(specs) == 6 and len({s.seed for s in specs}) == 6
    with pytest.raises(ExperimentError, match="unknown method"):
        trial_specs(["telepathy"], ["obstacle"], 1, 0)
    with pytest.raises(TrialError, match="unknown scene"):
        run_trial("voice", "moon", 0)


@pytest.mark.slow
def test_predefined_trial_reaches_the_goal_through_the_physics(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["trial", "--method", "predefined", "--scene", "no_obstacle", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is True
    # 0.1 m/s along the paper's ~0.9 m path: about 10 s, the paper's 10.4 s
    assert 8.0 < out["time_s"] < 16.0
    assert 0.8 < out["path_m"] < 1.1
    assert out["placement_error_m"] < 0.02
    assert out["n_commands"] == 1  # "approach"
    assert out["peak_ply_strain"] < 0.01
    assert out["force_mean_n"] < 10.0


@pytest.mark.slow
def test_voice_steps_end_within_their_tolerance_through_the_physics(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["trial", "--method", "voice", "--scene", "no_obstacle", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # Each step ends within 2 mm (the joint controller's integral holds the ply's pull),
    # none waits out the 15 s timeout: 15 steps in 64.7 s, the paper's 64.7 s, which the
    # operator's decision time is fitted to; one timeout would add 15 s.
    assert out["steps_timed_out"] == 0
    assert len(out["step_residuals_mm"]) >= 10 and max(out["step_residuals_mm"]) <= 2.0
    assert abs(out["time_s"] / 64.7 - 1.0) < 0.10


def test_one_strategy_per_method_in_the_papers_order() -> None:
    from comanip.experiments.metrics import METHODS

    assert tuple(STRATEGIES) == METHODS == (
        "compliance", "voice", "wrist", "predefined", "hybrid")
    assert [getattr(s, "__name__", "").lower() for s in STRATEGIES.values()] == list(METHODS)


def test_the_hands_period_divides_the_physics_rates() -> None:
    from comanip.experiments.operator.hands import hand_period

    cfg = load_operator_config()
    assert cfg.hand_rate_hz == 500.0
    assert hand_period(cfg, 0.001, 1) == (2, 0.002)  # one world at 1 kHz
    assert hand_period(cfg, 0.001, 2) == (2, 0.002)  # the 2 ms ply
    fast = dataclasses.replace(cfg, hand_rate_hz=1000.0)
    assert hand_period(fast, 0.001, 1) == (1, 0.001)
    assert hand_period(fast, 0.001, 2) == (2, 0.002)  # never between two ply steps
    assert hand_period(dataclasses.replace(cfg, hand_rate_hz=250.0), 0.001, 3) == (6, 0.006)
    with pytest.raises(ConfigError, match="hand_rate_hz: 300 Hz must be the control rate"):
        hand_period(dataclasses.replace(cfg, hand_rate_hz=300.0), 0.001, 1)


@pytest.mark.slow
def test_a_trial_does_not_depend_on_the_hands_rate() -> None:
    """Compliance (the person pulls the zero-stiffness arm through the sheet: the method
    most sensitive to how the hands move) with the hands re-aimed at 1 kHz and at 500 Hz.
    The band is the one the co-simulation is held to against one world: 5 % on time, 3 %
    on path (measured: 14.95 s / 1.022 m at 1 kHz against 15.10 s / 1.027 m at 500 Hz;
    seed 1 at 500 Hz gives 15.08 s / 1.006 m)."""
    cfg = load_operator_config()
    results = [run_trial("compliance", "no_obstacle", 0,
                         operator_config=dataclasses.replace(cfg, hand_rate_hz=rate)).metrics
               for rate in (1000.0, 500.0)]
    fast, slow = results
    assert fast.success and slow.success
    assert abs(fast.time_s - slow.time_s) <= 0.05 * slow.time_s, (fast.time_s, slow.time_s)
    assert abs(fast.path_m - slow.path_m) <= 0.03 * slow.path_m, (fast.path_m, slow.path_m)
    assert abs(fast.t_start_s - slow.t_start_s) < 0.05


def test_the_simulated_camera_reports_the_wrist_through_the_trackers_filter() -> None:
    # The perception node publishes the tracker's Kalman-filtered wrist, not raw detections:
    # the simulated camera does the same. A still hand, 3 s at 30 Hz with 1 cm of noise per
    # axis; measured: 6.0-6.4 mm RMS per axis against the hand (raw: 10 mm), as the real
    # pipeline's 6.4 mm on a moving wrist (docs/vision.md).
    from comanip.control.loop import ControlLoop
    from comanip.control.manager import ControllerManager
    from comanip.control.safety import SafetyLayer
    from comanip.coordinator.node import ControllerNode
    from comanip.experiments.operator.methods import make_operator
    from comanip.experiments.trial import node_config_for
    from comanip.sim.cosim import robot_for
    from comanip.sim.workcell.loader import load_workcell_config
    from comanip.sim.workcell.runtime import Workcell
    from comanip.sim.world import robot_spec

    op_cfg = load_operator_config()
    assert op_cfg.camera_noise_m == 0.01
    cell_cfg = load_workcell_config(scene="no_obstacle")
    spec = robot_spec()
    cell = Workcell.build(cell_cfg, spec)
    robot = robot_for(cell, spec)
    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active="position"),
                       SafetyLayer(dt=robot.dt, tau_max=robot.tau_max))
    node = ControllerNode(loop, node_config_for(cell_cfg, op_cfg))
    operator = make_operator("wrist", op_cfg, cell, node, np.zeros(3),
                             np.random.default_rng(0), lambda t, text: None)
    camera = operator.method.wrist
    seen: list[tuple[float, np.ndarray]] = []
    node.wrist_transforms.append(lambda pose: seen.append((pose.stamp, pose.position)) or pose)
    truth = {}
    for _ in range(3000):
        state = loop.tick()
        truth[round(state.t, 3)] = camera.wrist_position().copy()
        camera.camera(state)
    assert len(seen) == 89  # 30 Hz for 3 s, each a latency (60 ms) later
    error = np.array([p - truth[round(t, 3)] for t, p in seen if t > 0.5])
    rms = np.sqrt((error**2).mean(axis=0))
    assert np.all(rms < 0.0075) and np.all(rms > 0.004)
