"""The paper's experiment: methods x scenes x repetitions, in parallel processes, and its report."""

from __future__ import annotations

import functools
import os
import platform
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from comanip.errors import ComanipError
from comanip.experiments.config import Overrides, TrialConfig, trial_config
from comanip.experiments.metrics import METHODS
from comanip.experiments.operator.config import fit_provenance
from comanip.experiments.record import TrialRecord
from comanip.experiments.report import write_report
from comanip.experiments.trial import TrialResult, run_trial
from comanip.sim.workcell.config import SCENES

if TYPE_CHECKING:
    from comanip.perception.speech.inloop import VoiceConfig


class ExperimentError(ComanipError, ValueError):
    """An experiment request that cannot be run."""


@dataclass(frozen=True)
class TrialSpec:
    """One cell repetition of the matrix."""

    method: str
    scene: str
    rep: int
    seed: int


def trial_specs(methods: Sequence[str], scenes: Sequence[str], reps: int, seed: int
                ) -> list[TrialSpec]:
    """The matrix in the paper's order; each trial gets its own deterministic seed."""
    for m in methods:
        if m not in METHODS:
            raise ExperimentError(f"unknown method {m!r}; known: {list(METHODS)}")
    for s in scenes:
        if s not in SCENES:
            raise ExperimentError(f"unknown scene {s!r}; known: {list(SCENES)}")
    if reps < 1:
        raise ExperimentError(f"--reps must be >= 1, got {reps}")
    return [TrialSpec(m, s, r, seed * 1000 + 100 * SCENES.index(s) + 10 * METHODS.index(m) + r)
            for s in scenes for m in methods for r in range(reps)]


def run_trial_spec(spec: TrialSpec, config: TrialConfig, speech: str = "typed",
                   voice: VoiceConfig | None = None, record_dir: str | None = None
                   ) -> TrialResult:
    """One trial of the matrix under `config` (picklable, for worker processes)."""
    cfg = config.for_scene(spec.scene)
    taps: list[Any] = []
    if record_dir is not None:
        from comanip.experiments.replay import trial_tap

        path = Path(record_dir) / f"{spec.method}_{spec.scene}_{spec.rep}.mcap"
        taps.append(trial_tap(path, spec.method, spec.scene, spec.seed, speech=speech,
                              voice=voice, config=cfg))
    return run_trial(spec.method, spec.scene, spec.seed, speech=speech, voice=voice, taps=taps,
                     operator_config=cfg.operator, workcell_config=cfg.workcell,
                     safety_config=cfg.safety)


def _ratio(a: float, b: float) -> float | None:
    return round(a / b, 3) if b > 0 else None


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in ("comanip", "mujoco", "numpy", "numba", "ruckig"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "unknown"
    return out


def run_experiment(methods: Sequence[str] = METHODS, scenes: Sequence[str] = SCENES,
                   reps: int = 3, jobs: int = 2, out_dir: str | Path = "results",
                   seed: int = 0, progress: Callable[[TrialResult, int, int], None] | None = None,
                   speech: str = "typed", voice: VoiceConfig | None = None,
                   record_dir: str | Path | None = None, executor: str = "processes",
                   address: str | None = None, ply_timestep: float | None = None,
                   overrides: Overrides | None = None) -> dict[str, Any]:
    """Run the matrix, write results.json, report.md and the figures into out_dir.

    speech="audio": the operators speak through synthesis and the real recogniser.
    record_dir: one MCAP recording per trial there. executor="ray": the trials run as Ray
    tasks (on the cluster at `address`, else a local Ray instance), jobs unused.
    ply_timestep: the co-simulation's ply period (default: the workcell config's).
    overrides: by section, on the packaged configs (comanip.experiments.config); the
    effective config goes into results.json's run (its workcell without the scene, which
    each trial sets).
    """
    specs = trial_specs(methods, scenes, reps, seed)
    config = trial_config(None, overrides, ply_timestep)
    ply_timestep = config.workcell.physics.ply_timestep
    if jobs < 1:
        raise ExperimentError(f"--jobs must be >= 1, got {jobs}")
    if executor not in ("processes", "ray"):
        raise ExperimentError(f"unknown executor {executor!r}; known: processes, ray")
    run = functools.partial(run_trial_spec, config=config, speech=speech, voice=voice,
                            record_dir=None if record_dir is None else str(record_dir))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    results: dict[TrialSpec, TrialResult] = {}
    if executor == "ray":
        from comanip.experiments.ray_executor import run_on_ray

        results = run_on_ray(run, specs, address, progress)
    elif jobs == 1:
        for spec in specs:
            results[spec] = run(spec)
            if progress:
                progress(results[spec], len(results), len(specs))
    else:
        with ProcessPoolExecutor(max_workers=min(jobs, len(specs))) as pool:
            pending: dict[Future[TrialResult], TrialSpec] = {pool.submit(run, s): s for s in specs}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    spec = pending.pop(future)
                    results[spec] = future.result()
                    if progress:
                        progress(results[spec], len(results), len(specs))
    wall = time.perf_counter() - wall0
    ordered = [results[s] for s in specs]
    records: list[TrialRecord] = [r.record for r in ordered]
    sim_total = sum(r.sim_s for r in ordered)
    trial_wall = sum(r.wall_s for r in ordered)
    cell = config.for_scene("obstacle").workcell
    ob = cell.obstacle
    recorded = config.to_json()
    del recorded["workcell"]["scene"]
    run_info: dict[str, Any] = {
        "seed": seed,
        "reps": reps,
        "jobs": jobs,
        "executor": executor,
        "wall_time_s": round(wall, 1),
        # Simulated seconds per wall second of one process (trial time summed over trials).
        "real_time_factor": round(sim_total / trial_wall, 3) if trial_wall else None,
        # The same for stepping alone: all simulated time over the wall time less building.
        "stepping_real_time_factor": _ratio(sum(r.stepped_s for r in ordered),
                                            trial_wall - sum(r.build_s for r in ordered)),
        "simulated_s": round(sim_total, 1),
        "ply_timestep_s": ply_timestep,
        "cpu_count": os.cpu_count(),
        "versions": _versions(),
        "obstacle": {"center": list(ob.bar_center), "size": [ob.length, ob.profile, ob.profile]},
        "pick": list(cell.pick_position),
        "config": recorded,
    }
    calibration = fit_provenance()
    if calibration is not None:
        run_info["calibration"] = calibration
    if speech != "typed":
        from comanip.perception.speech.inloop import VoiceConfig

        run_info["speech"] = {"mode": speech, **asdict(voice or VoiceConfig())}
    paths = write_report(out, records, [r.metrics for r in ordered], run_info=run_info)
    return {"paths": {k: str(v) for k, v in paths.items()}, "run": run_info,
            "trials": [r.to_json() for r in ordered]}
