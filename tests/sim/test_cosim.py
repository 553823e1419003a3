"""Two-rate co-simulation (sim/cosim.py) against the one-world workcell it stands in for."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from comanip.errors import ConfigError
from comanip.experiments.operator.config import load_operator_config
from comanip.experiments.trial import run_trial
from comanip.robot.backend import RobotState
from comanip.sim.backend import SimRobot
from comanip.sim.cosim import CoupledRobot, robot_for
from comanip.sim.workcell.config import PhysicsConfig
from comanip.sim.workcell.holds import hold_solimp, hold_solref
from comanip.sim.workcell.loader import load_workcell_config
from comanip.sim.workcell.names import START_KEY
from comanip.sim.workcell.runtime import Workcell
from comanip.sim.world import robot_spec

KP = np.array([600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0])
KD = np.array([50.0, 50.0, 50.0, 20.0, 20.0, 20.0, 10.0])


def _cell(ply_timestep: float, scene: str = "no_obstacle") -> tuple[Workcell, object]:
    cfg = load_workcell_config(scene=scene, ply_timestep=ply_timestep)
    spec = robot_spec()
    return Workcell.build(cfg, spec), spec


def _joint_pd_tick(robot: SimRobot, q0: np.ndarray) -> RobotState:
    """One tick of a joint PD holding q0; the state it sensed."""
    s = robot.sense()
    robot.actuate(KP * (q0 - s.q) - KD * s.dq)
    return s


def _hold(robot: SimRobot, cell: Workcell, ticks: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Joint PD at the start pose while the hands lift the far edge 0.2 m; (TCP, wrench)
    every 100 ticks."""
    q0 = robot.state.q.copy()
    hands = cell.hand_positions()
    out = []
    for i in range(ticks):
        if i % cell.cfg.physics.ply_substeps == 0:
            lift = 0.2 * min(1.0, i / 500)
            cell.set_hand_positions(hands[0] + [0, 0, lift], hands[1] + [0, 0, lift])
        s = _joint_pd_tick(robot, q0)
        if i % 100 == 99:
            out.append((s.tcp_position.copy(), robot.external_wrench()))
    return out


@pytest.fixture(scope="module")
def one_world() -> list[tuple[np.ndarray, np.ndarray]]:
    cell, _ = _cell(0.001)
    return _hold(SimRobot(cell.model, cell.data, keyframe=START_KEY), cell, 1500)


def test_robot_for_picks_one_world_or_the_coupling() -> None:
    cell, spec = _cell(0.001)
    assert type(robot_for(cell, spec)) is SimRobot
    cell, spec = _cell(0.002)
    robot = robot_for(cell, spec)
    assert isinstance(robot, CoupledRobot) and robot.ratio == 2 and robot.dt == 0.001
    assert robot.model.nv == 9 and cell.model.opt.timestep == pytest.approx(0.002)
    np.testing.assert_allclose(robot.state.q, cell.cfg.close_to_pick, atol=1e-12)


def test_coupling_at_the_same_rate_reproduces_one_world(one_world: list) -> None:
    cell, spec = _cell(0.001)
    coupled = _hold(CoupledRobot(spec, cell), cell, 1500)
    for (tcp_a, f_a), (tcp_b, f_b) in zip(one_world, coupled, strict=True):
        assert np.abs(tcp_a - tcp_b).max() < 5e-5  # m: the pull arrives one solve apart
        assert np.linalg.norm(f_a[:3] - f_b[:3]) < 0.03 * np.linalg.norm(f_a[:3]) + 0.05
    assert min(np.linalg.norm(f[:3]) for _, f in one_world[5:]) > 2.0  # a real load


def test_ply_at_2_ms_pulls_the_arm_as_one_world_does(one_world: list) -> None:
    cell, spec = _cell(0.002)
    coupled = _hold(CoupledRobot(spec, cell), cell, 1500)
    for (tcp_a, f_a), (tcp_b, f_b) in zip(one_world[5:], coupled[5:], strict=True):
        assert np.abs(tcp_a - tcp_b).max() < 3e-4  # m, under a stiff joint PD
        assert np.linalg.norm(f_a[:3] - f_b[:3]) < 0.05 * np.linalg.norm(f_a[:3]) + 0.1
    # The coupling's force is the cell's grip force, seen by the arm.
    np.testing.assert_allclose(coupled[-1][1][:3], cell.gripper_force(), atol=0.05)


def _follow_noisy_wrist(robot: SimRobot, cell: Workcell) -> list[tuple[float, float]]:
    """The trial's compliance controller following a still wrist seen by a noisy 30 Hz
    camera (1 cm per axis) while the hands lift the far edge 0.25 m: (mean |F|, mean TCP
    z) per 0.5 s."""
    from comanip.control.loop import ControlLoop
    from comanip.control.manager import ControllerManager
    from comanip.coordinator.node import ControllerNode
    from comanip.core.messages import WristPose
    from comanip.experiments.trial import node_config_for

    loop = ControlLoop(robot, ControllerManager(dt=robot.dt, active="position"))
    node = ControllerNode(loop, node_config_for(cell.cfg, load_operator_config()))
    node.holding_ply = True
    node.submit("activate compliance controller")
    loop.run_for(2.0)
    node.submit("follow my hand")
    loop.run_for(0.5)
    assert node.wrist_following
    wrist = loop.state.tcp_position + np.asarray(node.cfg.wrist_offset_m)
    hands, rng = cell.hand_positions(), np.random.default_rng(0)
    force, z, out = [], [], []
    for i in range(3000):
        lift = np.array([0.02, 0.0, 0.25]) * min(1.0, i / 1500)
        cell.set_hand_positions(hands[0] + lift, hands[1] + lift)
        if i % 33 == 0:
            node.on_wrist_pose(WristPose(loop.state.t, wrist + rng.normal(0.0, 0.01, 3), 0.95,
                                         0.0))
        loop.tick()
        force.append(float(np.linalg.norm(robot.external_wrench()[:3])))
        z.append(float(loop.state.tcp_position[2]))
        if i % 500 == 499:
            out.append((float(np.mean(force)), float(np.mean(z))))
            force, z = [], []
    return out


def test_compliant_following_of_a_noisy_wrist_feels_the_ply_as_one_world_does() -> None:
    """The stiff-PD tests above, under the trial's compliant controller and camera noise:
    the arm moves with the pull, so a coupling lag would show as force or drift."""
    cell, _ = _cell(0.001)
    one = _follow_noisy_wrist(SimRobot(cell.model, cell.data, keyframe=START_KEY), cell)
    cell, spec = _cell(0.002)
    two = _follow_noisy_wrist(CoupledRobot(spec, cell), cell)
    for (f_a, z_a), (f_b, z_b) in zip(one, two, strict=True):
        assert abs(f_a - f_b) < 0.04 * f_a + 0.1  # N (measured: within 2.7 %)
        assert abs(z_a - z_b) < 7.5e-4  # m (measured: 0.3 mm; without the ply's torque, 2 mm)
    assert max(f for f, _ in one) > 4.0  # the lifted sheet pulls


def test_released_grip_puts_no_force_on_the_arm() -> None:
    cell, spec = _cell(0.002)
    robot = CoupledRobot(spec, cell)
    cell.set_grip(False)
    for _ in range(200):
        robot.step(np.zeros(7))
    assert not robot.data.qfrc_applied.any()


def _physics(**changes: object) -> PhysicsConfig:
    """The packaged physics section with `changes` (validated as a loaded one is)."""
    return dataclasses.replace(load_workcell_config().physics, **changes)  # type: ignore[arg-type]


def test_ply_timestep_must_be_a_whole_multiple_and_excludes_arm_contacts() -> None:
    with pytest.raises(ConfigError, match="whole multiple"):
        _physics(ply_timestep=0.0015)
    with pytest.raises(ConfigError, match="ply_timestep"):
        _physics(ply_timestep=0.005)
    with pytest.raises(ConfigError, match="robot_environment_contacts"):
        _physics(ply_timestep=0.002, robot_environment_contacts=True)
    _physics(ply_timestep=0.001, robot_environment_contacts=True)  # one world: fine


@pytest.mark.slow
def test_a_coupled_wrist_trial_settles_like_one_world() -> None:
    # The wrist trial is the one whose sheet buckled under a 2.5-step hold at 2 ms.
    short = dataclasses.replace(load_operator_config(), time_limit_s=60.0)
    results = {}
    for ply in (0.001, 0.002):
        cfg = load_workcell_config(scene="no_obstacle", ply_timestep=ply)
        results[ply] = run_trial("wrist", "no_obstacle", 0, workcell_config=cfg,
                                 operator_config=short)
    one, two = results[0.001], results[0.002]
    assert one.metrics.success and two.metrics.success
    # Within 5 % of the trial's time and 5 cm of its path (benchmarks/workcell.py --trials
    # has both models' figures, docs/performance.md).
    assert abs(one.metrics.time_s - two.metrics.time_s) < 0.05 * one.metrics.time_s
    assert abs(one.metrics.path_m - two.metrics.path_m) < 0.05


def _cpu_s_per_block(robot: SimRobot, ticks: int = 200) -> float:
    """CPU seconds of the whole process (a stepping thread would count) for `ticks` joint-PD
    ticks at the robot's current pose."""
    q0 = robot.state.q.copy()
    t0 = time.process_time()
    for _ in range(ticks):
        _joint_pd_tick(robot, q0)
    return time.process_time() - t0


def test_the_coupling_steps_the_scene_faster_than_one_world() -> None:
    """Why co-simulation exists. Blocks of the two alternate and each keeps its fastest, so a
    busy neighbour slows both alike; comparing two whole trials' wall times, one after the
    other, failed CI at 1.20x (0.99 against 0.82x real time)."""
    cell, _ = _cell(0.001)
    one = SimRobot(cell.model, cell.data, keyframe=START_KEY)
    cell, spec = _cell(0.002)
    two = CoupledRobot(spec, cell)
    blocks: dict[SimRobot, list[float]] = {one: [], two: []}
    for _ in range(6):
        for robot, times in blocks.items():
            times.append(_cpu_s_per_block(robot))
    ratio = min(blocks[one]) / min(blocks[two])
    assert ratio > 1.3  # measured 1.57-1.69 (0.49-0.55 against 0.31-0.32 ms a tick)


def test_holds_span_at_least_five_ply_steps() -> None:
    ply = load_workcell_config().ply
    assert hold_solref(ply, _physics(ply_timestep=0.001)) == (0.005, 1.0)  # unchanged
    assert hold_solref(ply, _physics(ply_timestep=0.002)) == pytest.approx((0.01, 1.0))
    # ... with the same give at rest: 1 - d scaled by (0.005 / 0.01)^2.
    assert hold_solimp(ply, _physics(ply_timestep=0.001)) == (0.9, 0.95, 0.001, 0.5, 2.0)
    assert hold_solimp(ply, _physics(ply_timestep=0.002)) == pytest.approx(
        (0.975, 0.9875, 0.001, 0.5, 2.0))
    cell, _ = _cell(0.002)
    np.testing.assert_allclose(cell.model.eq_solref[cell.grip_eq], [[0.01, 1.0]] * 3)
    np.testing.assert_allclose(cell.model.eq_solimp[cell.hand_eq, :2], [[0.975, 0.9875]] * 2)


def test_trial_cli_refuses_a_ply_timestep_that_is_no_multiple(capsys: pytest.CaptureFixture[str]
                                                               ) -> None:
    from comanip.cli import main

    rc = main(["trial", "--method", "predefined", "--ply-timestep", "0.0015", "--json"])
    assert rc == 2 and "whole multiple of physics.timestep" in capsys.readouterr().out


def test_experiment_passes_its_ply_timestep_to_every_trial(monkeypatch: pytest.MonkeyPatch
                                                           ) -> None:
    from comanip.cli import build_parser
    from comanip.experiments import runner
    from comanip.experiments.config import trial_config

    seen: list[tuple[str, float]] = []
    monkeypatch.setattr(runner, "run_trial", lambda *a, **k: seen.append(
        (k["workcell_config"].scene, k["workcell_config"].physics.ply_timestep)))
    spec = runner.trial_specs(["wrist"], ["obstacle"], 1, seed=0)[0]
    runner.run_trial_spec(spec, trial_config(None, ply_timestep=0.002))
    runner.run_trial_spec(spec, trial_config())
    assert seen == [("obstacle", 0.002), ("obstacle", load_workcell_config().physics.ply_timestep)]
    args = build_parser().parse_args(["experiment", "--ply-timestep", "0.002"])
    assert args.ply_timestep == 0.002
    with pytest.raises(ConfigError, match="whole multiple"):
        load_workcell_config(ply_timestep=0.0025)
