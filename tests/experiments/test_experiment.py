"""The reduced experiment (every method in both scenes, one repetition): what must come out."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from comanip.experiments.report import check_orderings
from comanip.experiments.runner import run_experiment


@pytest.fixture(scope="module")
def experiment(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("experiment")
    summary = run_experiment(reps=1, jobs=2, out_dir=out, seed=0)
    summary["out"] = out
    return summary


@pytest.mark.slow
def test_every_trial_succeeds(experiment: dict[str, Any]) -> None:
    failed = [(t["method"], t["scene"], t["failure_reason"]) for t in experiment["trials"]
              if not t["success"]]
    assert not failed


# The paper's orderings that the simulation reproduces reliably, in every scene, from a
# single repetition. The report checks all 14; "compliance faster than wrist" holds in the
# 3-repetition means but by 1-3 s (a single obstacle trial can tie), "wrist lowest mean
# force" and "voice path longest" not in every cell: see the README.
REQUIRED = (
    "predefined fastest",
    "voice slowest",
    "compliance highest mean force",
)


@pytest.mark.slow
def test_the_papers_orderings_hold(experiment: dict[str, Any]) -> None:
    import dataclasses

    from comanip.experiments.metrics import TrialMetrics, aggregate

    names = {f.name for f in dataclasses.fields(TrialMetrics)}  # not the run figures
    metrics = [TrialMetrics.from_json({k: v for k, v in t.items() if k in names})
               for t in experiment["trials"]]
    checks = check_orderings(aggregate(metrics))
    required = [c for c in checks if any(name in c.name for name in REQUIRED)]
    assert len(required) == 2 * len(REQUIRED)
    broken = [f"{c.name}: {c.detail}" for c in required if not c.holds]
    assert not broken


@pytest.mark.slow
def test_report_files_are_written(experiment: dict[str, Any]) -> None:
    out: Path = experiment["out"]
    results = json.loads((out / "results.json").read_text())
    assert {"trials", "cells", "run"} <= set(results)
    assert len(results["cells"]) == 10
    for cell in results["cells"]:
        assert {"method", "scene", "time_s", "path_m", "force_mean_n", "force_peak_n",
                "success"} <= set(cell)
    report = (out / "report.md").read_text()
    assert "Table I" in report and "real-time factor" in report.lower()
    for name in ("table1.png", "fig7_force.png", "fig8a_time_to_distance.png", "fig8b_paths.png"):
        assert (out / name).stat().st_size > 10_000
