"""`comanip trial`/`experiment` output options: which taps, and where each trial's file goes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from tests.conftest import require

from comanip.cli import build_parser
from comanip.experiments import runner
from comanip.experiments.config import trial_config
from comanip.experiments.options import trial_taps


def test_trial_options_make_the_taps(tmp_path: Path) -> None:
    require("mcap", extra="record")
    args = build_parser().parse_args([
        "trial", "--method", "voice", "--seed", "3", "--record", str(tmp_path / "a.mcap"),
        "--rerun", str(tmp_path / "a.rrd"), "--video", str(tmp_path / "a.mp4"),
    ])
    taps = trial_taps(args)
    assert [type(t).__name__ for t in taps] == ["RecordTap", "RerunTap", "VideoTap"]
    meta = taps[0].metadata
    assert (meta["kind"], meta["method"], meta["scene"], meta["seed"]) == (
        "trial", "voice", "no_obstacle", 3)
    assert trial_taps(build_parser().parse_args(["trial", "--method", "voice"])) == []


def test_experiment_records_one_file_per_trial(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    require("mcap", extra="record")
    seen: list[Any] = []
    monkeypatch.setattr(runner, "run_trial", lambda *a, **k: seen.append((a, k["taps"])))
    spec = runner.trial_specs(["wrist"], ["obstacle"], 2, seed=0)[1]
    runner.run_trial_spec(spec, trial_config(), record_dir=str(tmp_path))
    (method, scene, seed), taps = seen[0]
    assert (method, scene, seed) == ("wrist", "obstacle", spec.seed)
    assert taps[0].path == tmp_path / "wrist_obstacle_1.mcap"
    assert taps[0].metadata["seed"] == spec.seed
    assert taps[0].metadata["config"] == trial_config("obstacle").to_json()
    args = build_parser().parse_args(["experiment", "--record", "out", "--executor", "ray",
                                      "--address", "ray://head:10001"])
    assert (args.record, args.executor, args.address) == ("out", "ray", "ray://head:10001")
