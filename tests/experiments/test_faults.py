"""Fault injection: argument checks, and each fault once in whole trials (slow), in the
cheapest method where it applies, with what must hold in numbers."""

from __future__ import annotations

import json
from typing import Any

import pytest

from comanip.cli import build_parser, main
from comanip.experiments.faults import FAULTS, FaultError, FaultSpec, check_faults, parse_fault
from comanip.experiments.operator.config import load_operator_config
from comanip.experiments.trial import run_trial

SAFE_WITHIN_S = 0.3


def test_a_fault_is_name_at_seconds() -> None:
    assert parse_fault("camera_dropout@5") == FaultSpec("camera_dropout", 5.0)
    assert parse_fault("torque_nan@0.25") == FaultSpec("torque_nan", 0.25)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("camera_dropout", "a fault is NAME@T_S (e.g. camera_dropout@5), got 'camera_dropout'"),
        ("laser@3", "unknown fault 'laser'; known: ['camera_dropout', 'wrist_jump'"),
        ("torque_nan@soon", "fault torque_nan: the time must be a number of seconds >= 0, "
                            "got 'soon'"),
        ("torque_nan@-1", "fault torque_nan: the time must be a number of seconds >= 0, got -1"),
        ("torque_nan@nan", "the time must be a number of seconds >= 0, got nan"),
    ],
)
def test_a_bad_fault_says_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(FaultError) as err:
        parse_fault(text)
    assert message in str(err.value)


def test_a_fault_must_apply_to_the_method_and_come_in_time() -> None:
    with pytest.raises(FaultError, match=r"wrist_jump does not apply to method 'voice' "
                                         r"\(applies to: wrist, hybrid\)"):
        check_faults([FaultSpec("wrist_jump", 3.0)], "voice", 180.0)
    with pytest.raises(FaultError, match=r"after the trial's time limit \(180 s\)"):
        check_faults([FaultSpec("torque_nan", 200.0)], "voice", 180.0)
    check_faults([FaultSpec(name, 1.0) for name in FAULTS if name != "wrist_jump"], "voice", 9.0)


def test_the_cli_rejects_a_bad_fault_before_running(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(["trial", "--method", "voice", "--fault", "laser@3"])
    assert exit_.value.code == 2
    assert "argument --fault: unknown fault 'laser'" in capsys.readouterr().err
    assert main(["trial", "--method", "voice", "--fault", "wrist_jump@3", "--json"]) == 2
    assert json.loads(capsys.readouterr().out) == {
        "error": "fault wrist_jump does not apply to method 'voice' (applies to: wrist, hybrid)"}


def _check(report: dict[str, Any], clears: bool = True) -> None:
    """What must hold for every fault."""
    assert report["peak_speed_ratio"] <= 1.0, report  # no TCP jump
    assert report["ply_held"], report
    assert report["time_to_safe_s"] is not None and report["time_to_safe_s"] <= SAFE_WITHIN_S, \
        report
    assert report["recovered"] is clears, report


@pytest.fixture(scope="module")
def predefined() -> dict[str, Any]:
    """One predefined-trajectory trial (the shortest) with six faults, one after another."""
    faults = ["torque_nan@1", "ply_snag@3", "stale_commands@6.5", "speech_engine_crash@8",
              "asr_garbage@9.5", "second_person@11"]
    return run_trial("predefined", "no_obstacle", 0, faults=faults).to_json()


@pytest.mark.slow
def test_six_faults_in_one_trial_each_reach_their_safe_state(predefined: dict[str, Any]) -> None:
    assert predefined["success"], predefined["failure_reason"]
    reports = {f["name"]: f for f in predefined["faults"]}
    assert list(reports) == ["torque_nan", "ply_snag", "stale_commands", "speech_engine_crash",
                             "asr_garbage", "second_person"]
    for report in reports.values():
        _check(report)
    assert reports["torque_nan"]["safe_state"] == "torque_substituted"
    assert reports["torque_nan"]["time_to_safe_s"] == 0.0  # the same tick
    assert reports["stale_commands"]["time_to_safe_s"] == pytest.approx(0.1, abs=0.002)
    assert reports["speech_engine_crash"]["time_to_safe_s"] <= 0.25 + 0.001
    assert reports["second_person"]["safe_state"] == "ssm_stop"
    assert reports["second_person"]["time_to_safe_s"] < 0.04  # within a camera frame
    # Each garbage utterance answered (here refused as it was heard: the longest wait for an
    # answer is 0 s); one never answered leaves time_to_safe_s None.
    assert reports["asr_garbage"]["detail"] == "5/5 refused"
    assert reports["asr_garbage"]["safe_state"] == "garbage_refused"
    snag = reports["ply_snag"]
    assert snag["safe_state"] == "force_hold"
    assert 35.0 < snag["peak_force_n"] < 60.0  # caught at 35 N; the ply never pulled hard
    extra = predefined["extra"]
    assert extra["safety_force"] == 1 and extra["safety_ssm"] == 1
    assert extra["safety_commands"] == 1 and extra["safety_heartbeat_speech"] == 1
    assert extra["safety_nonfinite_torque"] == 1
    assert extra["interventions"] >= 6


@pytest.mark.slow
def test_wrist_faults_hold_the_reference_and_following_resumes() -> None:
    data = run_trial("wrist", "no_obstacle", 0,
                     faults=["wrist_jump@6", "camera_dropout@9"]).to_json()
    jump, dropout = data["faults"]
    _check(jump, clears=data["success"])
    _check(dropout, clears=data["success"])
    assert jump["safe_state"] == "detection_rejected"
    assert jump["time_to_safe_s"] < 0.1  # the detection's own latency (60 ms) and a frame
    assert dropout["time_to_safe_s"] <= 0.25 + 1 / 30 + 1e-3
    assert dropout["peak_tcp_speed_mps"] < 0.5
    assert data["success"], data["failure_reason"]  # following resumed and placed the ply


@pytest.mark.slow
def test_an_operator_who_lets_go_leaves_the_ply_in_the_gripper() -> None:
    cfg = load_operator_config(time_limit_s=8.0)
    # At 5.2 s the person is leading the compliant arm at 8 cm/s: let go there, the arm must
    # come to rest (below the standstill speed for 0.5 s) with the ply still in the gripper.
    data = run_trial("compliance", "no_obstacle", 0, faults=["operator_lets_go@5.2"],
                     operator_config=cfg).to_json()
    report = data["faults"][0]
    _check(report, clears=False)  # the person does not take the ply again
    assert not data["success"]  # nobody steers the compliant robot any more
    assert report["peak_force_n"] < 35.0  # the ply's weight, not a pull
    assert report["peak_tcp_speed_mps"] > 0.05  # it was moving when let go (measured 0.089)
    assert 0.05 < report["time_to_safe_s"] == report["time_to_standstill_s"]  # measured 0.15
