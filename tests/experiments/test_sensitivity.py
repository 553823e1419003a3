"""`comanip sensitivity`: each fitted parameter at its range's ends, and the ranking."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from comanip.experiments.calibrate import CalibrationSpec, load_calibration_spec
from comanip.experiments.sensitivity import run_sensitivity


@pytest.mark.slow
def test_slower_pulling_is_a_slower_compliance_trial_and_the_ranking_is_checked(
        tmp_path: Path) -> None:
    pull = load_calibration_spec().parameter("pull_speed_mps")
    spec = CalibrationSpec(seed=0, reps=1, xatol=0.1, maxiter=1, parameters=(pull,))
    data = run_sensitivity(tmp_path, jobs=2, spec=spec, methods=("compliance", "predefined"))
    base = data["baseline_s"]
    assert set(base) == {"compliance", "predefined"}
    slow, fast = data["rows"]
    assert (slow["value"], fast["value"]) == (pull.lo, pull.hi)
    # 5 cm/s against 30 cm/s over the same metre: the slow end is the slower trial, and
    # the baseline (the fitted speed, in between) lies between them.
    t_slow, t_fast = slow["times_s"]["compliance"], fast["times_s"]["compliance"]
    assert t_slow > base["compliance"] > t_fast
    assert slow["ranking"] == ["predefined", "compliance"] and slow["ranking_holds"]
    assert json.loads((tmp_path / "sensitivity.json").read_text()) == data
    report = (tmp_path / "sensitivity.md").read_text()
    assert f"| pull_speed_mps | {slow['fitted']:g} | 0.05 |" in report
    assert (tmp_path / "sensitivity.png").stat().st_size > 10_000
