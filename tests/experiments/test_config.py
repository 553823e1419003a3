"""A trial's effective config: packaged sections, --config overrides, what is recorded."""

from __future__ import annotations

import json
import pathlib

import pytest

from comanip.cli import main
from comanip.errors import ConfigError
from comanip.experiments.config import TrialConfig, read_config_file, trial_config


def test_overrides_change_only_their_keys_and_the_record_rebuilds_the_config() -> None:
    packaged = trial_config("obstacle")
    cfg = trial_config("obstacle", {"operator": {"reaction_s": 0.4},
                                    "safety": {"force": {"limit_n": 30.0}},
                                    "workcell": {"ply": {"mass": 0.35}}}, ply_timestep=0.002)
    assert (cfg.operator.reaction_s, packaged.operator.reaction_s) == (0.4, 0.5)
    assert cfg.operator.decision_s == packaged.operator.decision_s
    assert (cfg.safety.force.limit_n, cfg.safety.force.release_n) == (30.0, 25.0)
    assert (cfg.workcell.ply.mass, cfg.workcell.ply.length) == (0.35, 0.9)
    assert cfg.workcell.physics.ply_timestep == 0.002 and cfg.workcell.scene == "obstacle"
    recorded = json.loads(json.dumps(cfg.to_json()))  # as results.json / MCAP hold it
    assert recorded["workcell"]["goal_position"] == [0.64293, -0.06159, 0.15659]
    assert TrialConfig.from_json(recorded) == cfg
    assert cfg.for_scene("no_obstacle") == trial_config(
        "no_obstacle", {"operator": {"reaction_s": 0.4}, "safety": {"force": {"limit_n": 30.0}},
                        "workcell": {"ply": {"mass": 0.35}}}, ply_timestep=0.002)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("operator: {reaction_s: 9}\n", "operator: `reaction_s` must be in [0, 5], got 9.0"),
        ("safety: {force: {limit_n: 30, release_n: 40}}\n",
         "safety: `force.release_n` must be in (0, 30], got 40.0"),
        ("workcell: {ply: {mas: 0.3}}\n", "workcell: unknown workcell key(s) ['ply.mas']"),
        ("workcell: {scene: obstacle}\n", "workcell: `scene` is chosen per trial"),
        ("operators: {}\n", "unknown config section(s) ['operators']; allowed: "
                            "['operator', 'safety', 'workcell']"),
    ],
)
def test_a_bad_config_file_is_one_error_naming_file_section_and_key(
        tmp_path: pathlib.Path, text: str, message: str) -> None:
    path = tmp_path / "over.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        read_config_file(path)
    assert str(err.value).startswith(f"{path}: ")
    assert message in str(err.value)


@pytest.mark.parametrize("command", [["trial", "--method", "voice"], ["experiment", "--out"],
                                     ["node", "control"]])
def test_commands_refuse_a_bad_config_with_status_2_and_one_line(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str], command: list[str]) -> None:
    path = tmp_path / "over.yaml"
    path.write_text("safety: {tcp: {robot_led_mps: 7}}\n")
    if command[-1] == "--out":
        command = [*command, str(tmp_path / "out")]
    assert main([*command, "--config", str(path)]) == 2
    out = capsys.readouterr()
    lines = (out.out + out.err).strip().splitlines()
    assert len(lines) == 1
    assert f"{path}: safety: `tcp.robot_led_mps` must be in (0, 3], got 7.0" in lines[0]
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


@pytest.mark.slow
def test_an_experiment_records_its_effective_config(tmp_path: pathlib.Path) -> None:
    from comanip.experiments.runner import run_experiment

    summary = run_experiment(["predefined"], ["obstacle"], 1, 1, tmp_path,
                             overrides={"operator": {"time_limit_s": 0.5},
                                        "safety": {"force": {"limit_n": 30.0}}})
    run = json.loads((tmp_path / "results.json").read_text())["run"]
    assert run["config"] == summary["run"]["config"]
    assert run["config"]["operator"]["time_limit_s"] == 0.5
    assert run["config"]["safety"]["force"]["limit_n"] == 30.0
    assert "scene" not in run["config"]["workcell"]  # each trial's own
    assert run["config"]["workcell"]["physics"]["ply_timestep"] == run["ply_timestep_s"] == 0.001
    assert summary["trials"][0]["success"] is False  # 0.5 s is too short to place the ply


def test_the_nodes_take_the_safety_section(tmp_path: pathlib.Path) -> None:
    from comanip.cli import build_parser
    from comanip.cli.node import _safety
    from comanip.control.safety import kernel
    from comanip.nodes.split import SetpointFollower

    path = tmp_path / "over.yaml"
    path.write_text("safety: {torque: {rate_nm_per_s: 500}}\noperator: {reaction_s: 0.4}\n")
    safety = _safety(build_parser().parse_args(["node", "control", "--config", str(path)]))
    assert safety.torque.rate_nm_per_s == 500.0 and safety.torque.limit_fraction == 1.0
    follower = SetpointFollower(0.001, safety=safety)
    assert follower.safety.params[kernel.DTAU] == pytest.approx(0.5)  # Nm per 1 ms tick
    assert _safety(build_parser().parse_args(["node", "control"])) is None  # the packaged
