"""Fitted and held-out cells against the paper: roles, ratios, intervals, bands."""

from __future__ import annotations

import numpy as np
import pytest

from comanip.experiments.metrics import TrialMetrics
from comanip.experiments.validation import (
    bootstrap_interval,
    cell_role,
    validation_lines,
    validation_rows,
)

CALIBRATION = {"command": "comanip calibrate --cells no_obstacle --out f.yaml", "seed": 0,
               "date": "2026-12-24", "cells": ["no_obstacle"],
               "methods": ["voice", "compliance"]}
PAPER = {("voice", "no_obstacle"): (64.7, 1.26), ("voice", "obstacle"): (60.7, 1.37),
         ("predefined", "no_obstacle"): (10.4, 0.84), ("compliance", "obstacle"): (31.1, 1.16)}


def _trial(method: str, scene: str, seed: int, time_s: float | None, path_m: float
           ) -> TrialMetrics:
    return TrialMetrics(method=method, scene=scene, seed=seed, success=time_s is not None,
                        failure_reason=None, t_start_s=1.0, t_settle_s=None, time_s=time_s,
                        path_m=path_m, force_mean_n=2.0, force_peak_n=5.0,
                        time_to_within_s={}, n_commands=12, obstacle_contacts=0,
                        peak_ply_strain=0.0, placement_error_m=0.0)


def test_roles_follow_the_fitted_scene_and_methods() -> None:
    assert cell_role("voice", "no_obstacle", CALIBRATION) == "fitted"
    assert cell_role("voice", "obstacle", CALIBRATION) == "held out"
    assert cell_role("predefined", "no_obstacle", CALIBRATION) == "predicted"
    assert cell_role("voice", "no_obstacle", None) == "predicted"


def test_the_bootstrap_interval_brackets_the_mean_and_is_reproducible() -> None:
    values = [60.0, 64.0, 70.0]
    lo, hi = bootstrap_interval(values)
    assert 60.0 <= lo < np.mean(values) < hi <= 70.0
    assert bootstrap_interval(values) == (lo, hi)
    assert bootstrap_interval([5.0, 5.0]) == (5.0, 5.0)


def test_rows_give_ratios_intervals_and_bands_per_role() -> None:
    trials = [_trial("voice", "no_obstacle", s, t, 1.26) for s, t in enumerate((62, 64, 66))]
    trials += [_trial("voice", "obstacle", s, t, 1.37 * 1.2) for s, t in enumerate((70, 72))]
    trials += [_trial("compliance", "obstacle", 0, None, 1.0),
               _trial("compliance", "obstacle", 1, 30.0, 1.0),
               _trial("hybrid", "obstacle", 0, 30.0, 1.0)]  # no paper cell: left out
    rows = {(r["method"], r["scene"]): r for r in validation_rows(trials, PAPER, CALIBRATION)}
    assert set(rows) == {("voice", "no_obstacle"), ("voice", "obstacle"),
                         ("compliance", "obstacle")}
    fitted = rows[("voice", "no_obstacle")]
    assert fitted["role"] == "fitted" and fitted["time_band"] == 0.10
    assert fitted["time_ratio"] == pytest.approx(64 / 64.7, abs=1e-3)
    lo, hi = fitted["time_interval"]
    assert 62 / 64.7 - 1e-3 <= lo < fitted["time_ratio"] < hi <= 66 / 64.7 + 1e-3
    assert fitted["time_in_band"] and fitted["path_in_band"]
    held = rows[("voice", "obstacle")]
    # 71 s is 1.17x the paper's 60.7 s: inside the held-out 20 %; the path 1.2x is not
    # inside its 15 %.
    assert held["role"] == "held out" and held["time_in_band"] and not held["path_in_band"]
    unsettled = rows[("compliance", "obstacle")]
    assert unsettled["time_ratio"] is None and unsettled["time_in_band"] is None
    assert unsettled["path_in_band"] is not None
    text = "\n".join(validation_lines(list(rows.values()), CALIBRATION))
    assert "fitted time ±10 %, path ±15 %; held out time ±20 %" in text
    assert "| voice | obstacle | held out | 1.17 [" in text
    assert "Fitted cells inside both bands: 1 of 1." in text
    assert "Held out cells inside both bands: 0 of 2." in text
    assert "No calibration is on record" in "\n".join(validation_lines([], None))


def test_the_section_rounds_a_ratio_once_as_table_i_does() -> None:
    # 64.66 s against the paper's 60.7 s is 1.0652: Table I says 1.07, and so must this
    # section (rounded to 3 digits first, then to 2, it read 1.06).
    trials = [_trial("voice", "obstacle", s, 64.66, 1.37) for s in range(3)]
    rows = validation_rows(trials, PAPER, CALIBRATION)
    assert rows[0]["time_ratio"] == pytest.approx(64.66 / 60.7)
    line = next(x for x in validation_lines(rows, CALIBRATION) if x.startswith("| voice"))
    assert "| 1.07 [1.07, 1.07] | yes |" in line
