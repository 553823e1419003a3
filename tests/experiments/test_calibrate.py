"""`comanip calibrate`: the spec, the shipped fit, a real (short) fit, and its output file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from comanip.cli import main
from comanip.errors import ConfigError
from comanip.experiments.calibrate import (
    CalibrationSpec,
    calibrate,
    fitted_yaml,
    load_calibration_spec,
)
from comanip.experiments.config import read_config_file, trial_config
from comanip.experiments.operator.config import (
    FITTED_OPERATOR_CONFIG,
    fit_provenance,
    load_operator_config,
)
from comanip.experiments.report import load_paper_table
from comanip.experiments.runner import run_trial_spec, trial_specs


def test_the_packaged_spec_fits_one_parameter_per_method_inside_its_bounds() -> None:
    spec = load_calibration_spec()
    assert [(p.name, p.method) for p in spec.parameters] == [
        ("decision_s", "voice"), ("wrist_speed_mps", "wrist"), ("reposition_s", "hybrid"),
        ("pull_speed_mps", "compliance")]
    assert spec.parameter("decision_s").lo == 0.6 and spec.parameter("decision_s").hi == 3.0
    assert (spec.seed, spec.reps) == (0, 2)


def test_the_shipped_fit_is_inside_the_human_ranges_and_says_how_it_was_made() -> None:
    spec = load_calibration_spec()
    data = yaml.safe_load(FITTED_OPERATOR_CONFIG.read_text())
    fitted = data["operator"]
    assert set(fitted) == {p.name for p in spec.parameters}
    cfg = load_operator_config()
    for p in spec.parameters:
        assert p.lo <= fitted[p.name] <= p.hi, p.name
        assert getattr(cfg, p.name) == fitted[p.name]  # the operator's defaults
    block = data["calibration"]
    assert block["command"].startswith("comanip calibrate --cells no_obstacle --out ")
    assert block["seed"] == spec.seed and block["cells"] == ["no_obstacle"]
    assert fit_provenance() == {"command": block["command"], "date": block["date"],
                                "seed": spec.seed, "cells": ["no_obstacle"],
                                "methods": ["voice", "wrist", "hybrid", "compliance"]}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("parameters: {speed: {method: voice, range: [0, 1]}}",
         "'speed' is not an operator parameter"),
        ("parameters: {decision_s: {method: talking, range: [0, 1]}}", "`method` must be"),
        ("parameters: {decision_s: {method: voice, range: [1, 40]}}",
         "range [1.0, 40.0] must be increasing and inside the parameter's bounds [0.0, 30.0]"),
        ("parameters: {decision_s: {method: voice, range: [2, 1]}}", "must be increasing"),
        ("reps: 1\nparameters: {decision_s: {method: voice, range: [1, 2]}}",
         "missing key 'seed'"),
        ("seed: 0\nreps: 0\nxatol: 0.1\nmaxiter: 3\n"
         "parameters: {decision_s: {method: voice, range: [1, 2]}}", "reps and maxiter"),
    ],
)
def test_a_bad_spec_is_a_config_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=None) as info:
        load_calibration_spec(path)
    assert message in str(info.value)


def test_bad_calibrate_requests_exit_2_before_running(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate", "--cells", "no_obstacle", "--out", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["calibrate", "--cells", "kitchen", "--out", str(tmp_path / "f.yaml")]) == 2
    assert not (tmp_path / "f.yaml").exists()


@pytest.mark.slow
def test_a_short_fit_finds_the_best_value_it_ran_and_its_file_configures_a_trial(
        tmp_path: Path) -> None:
    # Compliance, the quickest method, one trial per evaluation: the range's two ends, which
    # bracket the paper's 25.3 s, and one step of the root-find between them.
    pull = load_calibration_spec().parameter("pull_speed_mps")
    spec = CalibrationSpec(seed=0, reps=1, xatol=0.3, maxiter=1, parameters=(pull,))
    result = calibrate(["no_obstacle"], spec, jobs=1)
    runs = result.evaluations
    assert 3 <= len(runs) <= 4 and len({e.value for e in runs}) == len(runs)
    assert [e.value for e in runs[:2]] == [pull.lo, pull.hi]
    assert runs[0].residual > 0.0 > runs[1].residual  # slower than the paper, then faster
    value = result.values["pull_speed_mps"]
    best = result.best("pull_speed_mps")
    assert best.loss == min(e.loss for e in runs) and pull.lo <= value <= pull.hi
    assert value == round(value, 3)
    assert best.loss == pytest.approx(best.residual**2)
    # Slower pulling is a slower trial: the search sees the pace it fits.
    ordered = sorted(runs, key=lambda e: e.value)
    assert ordered[0].times_s["no_obstacle"][0] > ordered[-1].times_s["no_obstacle"][0]
    # The file configures the operator (its provenance block read past) and reproduces
    # the fitted trial's time exactly: deterministic for a seed.
    path = tmp_path / "fit.yaml"
    path.write_text(fitted_yaml(result, spec, "comanip calibrate --test"))
    overrides = read_config_file(path)
    assert overrides == {"operator": {"pull_speed_mps": value}}
    [trial] = trial_specs(["compliance"], ["no_obstacle"], 1, 0)
    again = run_trial_spec(trial, trial_config(None, overrides))
    assert again.metrics.time_s == best.times_s["no_obstacle"][0]
    cell = yaml.safe_load(path.read_text())["calibration"]["fitted_cells"]
    paper = load_paper_table()[("compliance", "no_obstacle")][0]
    assert cell["compliance/no_obstacle"]["paper_s"] == paper
    # A range whose ends are both faster than the paper's person: no root, the nearer end.
    fast = dataclasses.replace(pull, lo=0.2)
    spec = CalibrationSpec(seed=0, reps=1, xatol=0.3, maxiter=1, parameters=(fast,))
    result = calibrate(["no_obstacle"], spec, jobs=1)
    assert [e.value for e in result.evaluations] == [0.2, 0.3]
    assert all(e.residual < 0.0 for e in result.evaluations)
    assert result.values["pull_speed_mps"] == 0.2
