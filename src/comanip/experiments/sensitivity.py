"""`comanip sensitivity`: how each method's time moves when the operator is slower or
faster, each fitted parameter at the ends of its human range, and whether the methods'
ranking by time survives.

Every method is run once at the fitted values (the baseline), then each fitted parameter
at its range's low and high end with the others fitted, on the methods it acts on; the
ranking at each end takes the baseline time of the methods the parameter does not act
on. Writes sensitivity.json, sensitivity.md and sensitivity.png into the output folder.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

from comanip.experiments.calibrate import CalibrationSpec, load_calibration_spec
from comanip.experiments.config import trial_config
from comanip.experiments.metrics import METHODS
from comanip.experiments.runner import ExperimentError, TrialSpec, run_trial_spec, trial_specs


def _ranking(times: dict[str, float | None]) -> list[str]:
    done = {m: t for m, t in times.items() if t is not None}
    return sorted(done, key=lambda m: done[m])


def run_sensitivity(out_dir: str | Path, scene: str = "no_obstacle", jobs: int = 2,
                    seed: int = 0, spec: CalibrationSpec | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    methods: Sequence[str] = METHODS) -> dict[str, Any]:
    """Run the baseline and every parameter's ends (on `methods`); write the JSON, Markdown
    and figure."""
    spec = spec or load_calibration_spec()
    if jobs < 1:
        raise ExperimentError(f"--jobs must be >= 1, got {jobs}")
    base = trial_config()
    jobs_list: list[tuple[str | None, float | None, TrialSpec]] = [
        (None, None, s) for s in trial_specs(list(methods), [scene], 1, seed)]
    params = [p for p in spec.parameters if set(p.acts_on) & set(methods)]
    spec = replace(spec, parameters=tuple(params))
    for p in params:
        for value in (p.lo, p.hi):
            acting = [m for m in p.acts_on if m in methods]
            for s in trial_specs(acting, [scene], 1, seed):
                jobs_list.append((p.name, value, s))
    configs = [base if name is None else trial_config(None, {"operator": {name: value}})
               for name, value, _ in jobs_list]
    times: list[float | None] = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for i, trial in enumerate(pool.map(run_trial_spec, [j[2] for j in jobs_list], configs)):
            m = trial.metrics
            times.append(m.time_s if m.success else None)
            if progress:
                progress(i + 1, len(jobs_list))
    baseline = {j[2].method: t for j, t in zip(jobs_list, times, strict=True) if j[0] is None}
    rows = []
    for p in spec.parameters:
        fitted = getattr(base.operator, p.name)
        for value in (p.lo, p.hi):
            moved = {j[2].method: t for j, t in zip(jobs_list, times, strict=True)
                     if j[0] == p.name and j[1] == value}
            ranking = _ranking({**baseline, **moved})
            rows.append({"parameter": p.name, "fitted": fitted, "value": value,
                         "times_s": moved, "ranking": ranking,
                         "ranking_holds": ranking == _ranking(baseline)})
    data = {"scene": scene, "seed": seed, "baseline_s": baseline,
            "baseline_ranking": _ranking(baseline), "rows": rows}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sensitivity.json").write_text(json.dumps(data, indent=1) + "\n")
    (out / "sensitivity.md").write_text(_markdown(data) + "\n")
    _plot(out / "sensitivity.png", data, spec)
    return data


def _fmt(t: float | None) -> str:
    return "n/a" if t is None else f"{t:.1f}"


def _markdown(data: dict[str, Any]) -> str:
    base = data["baseline_s"]
    lines = [
        "# Sensitivity: the methods' times over the operator's human ranges",
        "",
        f"Scene {data['scene']}, seed {data['seed']}, one trial per point "
        "(`comanip sensitivity`). Each fitted parameter (config/calibration.yaml) at the "
        "low and the high end of its range, the others at their fitted values.",
        "",
        "Baseline (fitted values): " + ", ".join(f"{m} {_fmt(t)} s" for m, t in base.items())
        + f"; ranking {' < '.join(data['baseline_ranking'])}.",
        "",
        "| Parameter | Fitted | Value | Times [s] | Ranking by time | Same ranking |",
        "|---|---|---|---|---|---|",
    ]
    for r in data["rows"]:
        times = ", ".join(f"{m} {_fmt(t)} ({_fmt(base[m])})" for m, t in r["times_s"].items())
        lines.append(f"| {r['parameter']} | {r['fitted']:g} | {r['value']:g} | {times} "
                     f"| {' < '.join(r['ranking'])} | {'yes' if r['ranking_holds'] else 'no'} |")
    held = sum(r["ranking_holds"] for r in data["rows"])
    lines += ["", f"The baseline ranking survives {held} of {len(data['rows'])} range ends. "
              "Times in brackets: the baseline's."]
    return "\n".join(lines)


def _plot(path: Path, data: dict[str, Any], spec: CalibrationSpec) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    params = list(spec.parameters)
    fig = Figure(figsize=(3.2 * len(params), 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(params), sharey=True, squeeze=False)[0]
    base = data["baseline_s"]
    for ax, p in zip(axes, params, strict=True):
        name = p.name
        rows = [r for r in data["rows"] if r["parameter"] == name]
        fitted = rows[0]["fitted"]
        for method in (m for m in p.acts_on if m in base):
            points = sorted([(r["value"], r["times_s"].get(method)) for r in rows]
                            + [(fitted, base.get(method))])
            xs = [x for x, t in points if t is not None]
            ys = [t for _, t in points if t is not None]
            ax.plot(xs, ys, "o-", label=method)
        ax.axvline(fitted, color="0.6", linestyle=":")
        ax.set_xlabel(name)
        ax.legend(fontsize=8)
    axes[0].set_ylabel(f"trial time [s] ({data['scene']})")
    fig.suptitle("Method times over each fitted parameter's human range (dotted: fitted)")
    fig.savefig(path, dpi=120)


def register_progress(total_label: str) -> Callable[[int, int], None]:
    """A tqdm bar on stderr for run_sensitivity's progress."""
    import sys

    from tqdm import tqdm

    bar = tqdm(unit="trial", desc=total_label, file=sys.stderr)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return progress

