"""`comanip calibrate`: fit the operator parameters that set each method's pace to the
paper's Table I times on some cells (the no-obstacle scene), within human ranges.

The fit (config/calibration.yaml) is one 1-D search per parameter, in the file's order,
each over the trials of the one method it paces and given the values fitted before it: the
value at which the method's mean trial time is the paper's, the root of the log ratio
found by scipy.optimize.brentq between the range's ends. Where the ends do not bracket the
paper's time, the paper's person was slower (or faster) than the range allows and the
nearer end is taken. A root-find keeps a sign change in its bracket, so trial-to-trial
noise in the times cannot trap it in a local minimum of the squared ratio, as a bounded
minimisation was (a wrist fit stopped at 19 s where the range's end gave the paper's 34 s).
The value shipped is the evaluated one with the smallest squared log ratio. Every
evaluation runs the experiment's own trials (its seeds), so a fit is deterministic for a
seed on one machine; a candidate is rounded to 3 digits before it is run, so the value
shipped is one that was evaluated.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field, fields
from datetime import date
from pathlib import Path
from typing import Any

import yaml

from comanip.core.yaml_config import read_mapping
from comanip.errors import ConfigError
from comanip.experiments.config import trial_config
from comanip.experiments.metrics import METHODS
from comanip.experiments.operator.config import CALIBRATION_CONFIG, OperatorConfig
from comanip.experiments.report import PaperTable, load_paper_table
from comanip.experiments.runner import ExperimentError, TrialSpec, run_trial_spec, trial_specs
from comanip.sim.workcell.config import SCENES

DIGITS = 3  # a fitted value's decimals


@dataclass(frozen=True)
class FitParameter:
    """One fitted operator parameter: the method it paces and its human range."""

    name: str
    method: str  # the method whose trials it is fitted on
    lo: float
    hi: float
    acts_on: tuple[str, ...]  # every method whose pace it sets (`method` among them)


@dataclass(frozen=True)
class CalibrationSpec:
    """What to fit and how (config/calibration.yaml)."""

    seed: int
    reps: int
    xatol: float  # as a fraction of each range
    maxiter: int
    parameters: tuple[FitParameter, ...]

    def parameter(self, name: str) -> FitParameter:
        """The fitted parameter `name`."""
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)


def load_calibration_spec(path: str | Path = CALIBRATION_CONFIG) -> CalibrationSpec:
    """The fit's spec, checked: known operator keys and methods, ranges inside the keys'
    allowed bounds."""
    data = read_mapping(path, "calibration config")
    where = f"calibration config {path}"
    known = {f.name: f for f in fields(OperatorConfig)}
    params: list[FitParameter] = []
    for name, entry in (data.get("parameters") or {}).items():
        if name not in known:
            raise ConfigError(f"{where}: {name!r} is not an operator parameter")
        if not isinstance(entry, Mapping) or entry.get("method") not in METHODS:
            raise ConfigError(f"{where}: {name}: `method` must be one of {list(METHODS)}")
        lo, hi = (float(v) for v in entry.get("range", ()))
        allowed = known[name].metadata.get("range", (-math.inf, math.inf))[:2]
        if not allowed[0] <= lo < hi <= allowed[1]:
            raise ConfigError(f"{where}: {name}: range [{lo}, {hi}] must be increasing and "
                              f"inside the parameter's bounds {list(allowed)}")
        acts_on = tuple(entry.get("acts_on") or (entry["method"],))
        if entry["method"] not in acts_on or not set(acts_on) <= set(METHODS):
            raise ConfigError(f"{where}: {name}: `acts_on` must be methods, `method` among "
                              "them")
        params.append(FitParameter(name, str(entry["method"]), lo, hi, acts_on))
    if not params:
        raise ConfigError(f"{where}: no parameters to fit")
    try:
        spec = CalibrationSpec(int(data["seed"]), int(data["reps"]), float(data["xatol"]),
                               int(data["maxiter"]), tuple(params))
    except KeyError as exc:
        raise ConfigError(f"{where}: missing key {exc}") from None
    if spec.reps < 1 or spec.maxiter < 1 or not 0.0 < spec.xatol < 1.0:
        raise ConfigError(f"{where}: reps and maxiter must be >= 1, xatol in (0, 1)")
    return spec


@dataclass
class Evaluation:
    """One candidate value and the trials it gave."""

    parameter: str
    value: float
    times_s: dict[str, list[float]]  # scene -> trial times (a failed trial: the time limit)
    failed: int
    loss: float
    residual: float  # signed: the sum over scenes of log(simulated / paper)


@dataclass
class Calibration:
    """What a fit found: the values, each cell's fitted time, every evaluation."""

    cells: tuple[str, ...]
    seed: int
    values: dict[str, float] = field(default_factory=dict)
    evaluations: list[Evaluation] = field(default_factory=list)

    def best(self, name: str) -> Evaluation:
        """The evaluation of the value fitted for `name`."""
        return next(e for e in self.evaluations
                    if e.parameter == name and e.value == self.values[name])


def _log_ratios(times: Mapping[str, Sequence[float]], method: str, paper: PaperTable
                ) -> list[float]:
    return [math.log((sum(ts) / len(ts)) / paper[(method, scene)][0])
            for scene, ts in times.items()]


def calibrate(cells: Sequence[str] = ("no_obstacle",), spec: CalibrationSpec | None = None,
              jobs: int = 2, seed: int | None = None,
              progress: Callable[[Evaluation], None] | None = None) -> Calibration:
    """Fit spec's parameters, in order, to the paper's times on the scenes `cells`."""
    spec = spec or load_calibration_spec()
    for scene in cells:
        if scene not in SCENES:
            raise ExperimentError(f"unknown cell scene {scene!r}; known: {list(SCENES)}")
    if jobs < 1:
        raise ExperimentError(f"--jobs must be >= 1, got {jobs}")
    from scipy.optimize import brentq

    seed = spec.seed if seed is None else seed
    paper = load_paper_table()
    result = Calibration(tuple(cells), seed)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for p in spec.parameters:
            specs = trial_specs([p.method], list(cells), spec.reps, seed)
            cache: dict[float, Evaluation] = {}

            def residual(x: float, p: FitParameter = p, specs: list[TrialSpec] = specs,
                         cache: dict[float, Evaluation] = cache) -> float:
                value = round(float(x), DIGITS)
                if value not in cache:
                    evaluation = _evaluate(pool, specs, {**result.values, p.name: value},
                                           p, value, paper)
                    result.evaluations.append(evaluation)
                    cache[value] = evaluation
                    if progress:
                        progress(evaluation)
                return cache[value].residual

            if residual(p.lo) * residual(p.hi) < 0.0:
                brentq(residual, p.lo, p.hi, xtol=spec.xatol * (p.hi - p.lo),
                       maxiter=spec.maxiter, full_output=True, disp=False)
            # The best value evaluated (the search's last point may not be it; with no root
            # in the range, the nearer end).
            result.values[p.name] = min(cache, key=lambda v: (cache[v].loss, v))
    return result


def _evaluate(pool: Executor, specs: Sequence[TrialSpec], values: Mapping[str, float],
              p: FitParameter, value: float, paper: PaperTable) -> Evaluation:
    config = trial_config(None, {"operator": dict(values)})
    limit = config.operator.time_limit_s
    times: dict[str, list[float]] = {}
    failed = 0
    for spec, trial in zip(specs, pool.map(run_trial_spec, specs, [config] * len(specs)),
                           strict=True):
        m = trial.metrics
        if not m.success or m.time_s is None:
            failed += 1
        times.setdefault(spec.scene, []).append(m.time_s if m.success and m.time_s else limit)
    ratios = _log_ratios(times, p.method, paper)
    return Evaluation(p.name, value, times, failed, sum(r * r for r in ratios), sum(ratios))


def fitted_yaml(result: Calibration, spec: CalibrationSpec, command: str) -> str:
    """calibrate's output: a `--config` file of the fitted values, with how they came about
    (its `calibration:` block, which `--config` reads past)."""
    paper = load_paper_table()
    cells: dict[str, Any] = {}
    for p in spec.parameters:
        best = result.best(p.name)
        for scene, ts in best.times_s.items():
            mean = sum(ts) / len(ts)
            cells[f"{p.method}/{scene}"] = {
                "time_s": round(mean, 2), "paper_s": paper[(p.method, scene)][0],
                "ratio": round(mean / paper[(p.method, scene)][0], 3)}
    data = {
        "calibration": {
            "command": command, "date": date.today().isoformat(), "seed": result.seed,
            "cells": list(result.cells), "reps": spec.reps,
            "evaluations": len(result.evaluations),
            "ranges": {p.name: [p.lo, p.hi] for p in spec.parameters},
            "fitted_cells": cells,
        },
        "operator": dict(result.values),
    }
    head = ("# The operator's pace parameters, fitted by `comanip calibrate` to the paper's\n"
            "# Table I times (their ranges and sources: comanip/config/calibration.yaml).\n"
            "# Use it with `comanip experiment --config FILE`.\n")
    return head + yaml.safe_dump(data, sort_keys=False)


def main_progress(evaluation: Evaluation) -> None:
    """One line per evaluation on stderr."""
    means = ", ".join(f"{scene} {sum(ts) / len(ts):.1f} s"
                      for scene, ts in evaluation.times_s.items())
    failed = f", {evaluation.failed} failed" if evaluation.failed else ""
    print(f"  {evaluation.parameter} = {evaluation.value:g}: {means}{failed} "
          f"(loss {evaluation.loss:.4f})", file=sys.stderr, flush=True)
