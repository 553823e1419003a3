"""The experiment report: results.json, report.md and the paper's Table I, Fig. 7 and Fig. 8.

Figures are drawn on Agg canvases of their own (no pyplot state), so a report can be
written from any thread or process. The paper's Table I ships as package data.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch, Rectangle

from comanip.errors import ComanipError
from comanip.experiments.metrics import (
    METHODS,
    SCENES,
    CellSummary,
    TrialMetrics,
    aggregate,
    cell_key,
)
from comanip.experiments.record import TrialRecord
from comanip.experiments.validation import validation_lines, validation_rows

# (method, scene) -> (average time [s], path length [m]) as in the paper's Table I.
PaperTable = dict[tuple[str, str], tuple[float, float]]

# A cell whose time or path is further than this from the paper's is listed as a disagreement.
DISAGREE_FRACTION = 0.25
FIGURES = ("table1", "fig7_force", "fig8a_time_to_distance", "fig8b_paths")
FORCE_METHODS = ("compliance", "wrist", "hybrid")
_PAIR = ("compliance", "wrist")

_COLORS = {
    "compliance": "tab:blue",
    "voice": "tab:orange",
    "wrist": "tab:green",
    "predefined": "tab:red",
    "hybrid": "tab:purple",
}
_SCENE_TITLES = {"no_obstacle": "Without obstacle", "obstacle": "With obstacle"}
_RC: Any = {
    "font.size": 11,
    "axes.titlesize": 12,
    "axes.labelsize": 11,
    "legend.fontsize": 10,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "figure.titlesize": 13,
}


class ReportError(ComanipError, ValueError):
    """The report's inputs are inconsistent or the paper table is malformed."""


@dataclass(frozen=True)
class OrderingCheck:
    """One ordering the paper reports, whether the simulation reproduces it, and the numbers."""

    name: str
    holds: bool
    detail: str


def load_paper_table(path: str | Path | None = None) -> PaperTable:
    """Table I from `path`, or from the copy shipped with the package."""
    if path is None:
        text = resources.files("comanip.experiments").joinpath("paper_table1.json").read_text()
    else:
        text = Path(path).read_text()
    data = json.loads(text)
    if data.get("columns") != ["average_time_s", "path_length_m"] or "methods" not in data:
        raise ReportError(
            f"paper table {path or 'paper_table1.json'} must have columns "
            f"['average_time_s', 'path_length_m'] and 'methods', got keys {sorted(data)}"
        )
    table: PaperTable = {}
    for method, scenes in data["methods"].items():
        for scene, (time_s, path_m) in scenes.items():
            table[(method, scene)] = (float(time_s), float(path_m))
    return table


def _scene_title(scene: str) -> str:
    return _SCENE_TITLES.get(scene, scene)


def _color(method: str) -> str:
    return _COLORS.get(method, "tab:gray")


def _present(keys: Sequence[str], known: tuple[str, ...]) -> list[str]:
    """Distinct `keys` in the paper's order (unknown ones after, in first-seen order)."""
    seen = list(dict.fromkeys(keys))
    return sorted(seen, key=lambda k: (known.index(k) if k in known else len(known), seen.index(k)))


def _fmt(value: float | None, digits: int = 3, kind: str = "g") -> str:
    return "n/a" if value is None else f"{value:.{digits}{kind}}"


def _extreme(
    by_method: dict[str, CellSummary],
    scene: str,
    label: str,
    attr: str,
    unit: str,
    subject: str,
    among: Sequence[str],
    largest: bool,
) -> OrderingCheck:
    """Whether `subject` has the largest (smallest) `attr` of `among`, with all the values.

    A rival without a time (a trial that never settled) counts as slower than any time.
    """
    name = f"{scene}: {label}"
    among = [m for m in among if m in by_method or m == subject]
    raw = {m: getattr(by_method[m], attr) if m in by_method else None for m in among}
    if raw.get(subject) is None or len(raw) < 2:
        return OrderingCheck(name, False, f"n/a: no {attr} for {subject} or no rivals")
    values = {m: math.inf if v is None else float(v) for m, v in raw.items()}
    ranked = sorted(values.items(), key=lambda kv: kv[1])
    holds = all(
        (values[subject] > v if largest else values[subject] < v)
        for m, v in values.items()
        if m != subject
    )
    shown = (f"{m} {v:.3g}" if math.isfinite(v) else f"{m} n/a (unsettled)" for m, v in ranked)
    return OrderingCheck(name, holds, " < ".join(shown) + f" {unit}")


def check_orderings(cells: Sequence[CellSummary]) -> list[OrderingCheck]:
    """The orderings of the paper's section V, checked per scene on the simulated cells."""
    checks: list[OrderingCheck] = []
    for scene in _present([c.scene for c in cells], SCENES):
        by = {c.method: c for c in cells if c.scene == scene}
        every = _present(list(by), METHODS)
        for label, attr, unit, subject, among, largest in (
            ("predefined fastest", "time_s", "s", "predefined", every, False),
            ("voice slowest", "time_s", "s", "voice", every, True),
            ("compliance faster than wrist", "time_s", "s", "compliance", _PAIR, False),
            ("predefined path shortest", "path_m", "m", "predefined", every, False),
            ("voice path longest", "path_m", "m", "voice", every, True),
            ("compliance highest mean force (of compliance, wrist, hybrid)",
             "force_mean_n", "N", "compliance", FORCE_METHODS, True),
            ("wrist lowest mean force (of compliance, wrist, hybrid)",
             "force_mean_n", "N", "wrist", FORCE_METHODS, False),
        ):
            checks.append(_extreme(by, scene, label, attr, unit, subject, among, largest))
    return checks


def _jsonable(obj: Any) -> Any:
    """`obj` with numpy values as Python ones and non-finite floats as None."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=150)
    return path


def _representative(
    pairs: Sequence[tuple[TrialRecord, TrialMetrics]], method: str, scene: str
) -> tuple[TrialRecord, TrialMetrics] | None:
    """The cell's trial whose time is nearest the cell's median (successful ones first)."""
    cand = [p for p in pairs if p[1].method == method and p[1].scene == scene]
    if not cand:
        return None
    timed = [p for p in cand if p[1].success and p[1].time_s is not None] or [
        p for p in cand if p[1].time_s is not None
    ]
    if not timed:
        return cand[0]
    median = float(np.median([p[1].time_s for p in timed]))
    return min(timed, key=lambda p: abs(float(p[1].time_s or 0.0) - median))


def _plot_table1(path: Path, cells: Sequence[CellSummary], paper: PaperTable) -> Path:
    scenes = _present([c.scene for c in cells] + [s for _, s in paper], SCENES)
    fig = Figure(figsize=(6.0 * len(scenes), 8.0), layout="constrained")
    axes = fig.subplots(2, len(scenes), squeeze=False)
    for col, scene in enumerate(scenes):
        sim = {c.method: c for c in cells if c.scene == scene}
        methods = _present(list(sim) + [m for m, s in paper if s == scene], METHODS)
        x = np.arange(len(methods))
        for row, (attr, std_attr, idx, ylabel, digits) in enumerate(
            (("time_s", "time_std_s", 0, "average time [s]", 1),
             ("path_m", "path_std_m", 1, "path length [m]", 2))
        ):
            ax: Axes = axes[row, col]
            for i, m in enumerate(methods):
                c = sim.get(m)
                value = None if c is None else getattr(c, attr)
                if value is not None and c is not None:
                    std = getattr(c, std_attr) or 0.0
                    ax.bar(x[i] - 0.2, value, 0.4, color=_color(m), yerr=std, capsize=4)
                    ax.annotate(f"{value:.{digits}f}", (x[i] - 0.2, value + std), ha="center",
                                va="bottom", xytext=(0, 3), textcoords="offset points",
                                fontsize=8)
                else:
                    why = "not run" if c is None else f"{c.n_success}/{c.n}\nsettled"
                    ax.annotate(f"n/a\n({why})", (x[i] - 0.2, 0), ha="center", va="bottom",
                                xytext=(0, 3), textcoords="offset points", fontsize=8)
                if (m, scene) in paper:
                    pv = paper[(m, scene)][idx]
                    ax.bar(x[i] + 0.2, pv, 0.4, facecolor="white", edgecolor=_color(m),
                           hatch="///", linewidth=1.2)
                    ax.annotate(f"{pv:.{digits}f}", (x[i] + 0.2, pv), ha="center", va="bottom",
                                xytext=(0, 3), textcoords="offset points", fontsize=8)
            ax.set_xticks(x, methods)
            ax.set_ylabel(ylabel)
            ax.set_title(f"{_scene_title(scene)}: {ylabel.split(' [')[0]}")
            ax.margins(y=0.15)
            ax.grid(axis="y", alpha=0.3)
    fig.legend(
        handles=[
            Patch(facecolor="0.5", label="simulation (mean ± sample std)"),
            Patch(facecolor="white", edgecolor="0.3", hatch="///", label="paper (real FR3)"),
        ],
        loc="outside lower center",
        ncols=2,
    )
    fig.suptitle("Table I: average time and path length, simulation vs paper")
    return _save(fig, path)


def _plot_force(path: Path, pairs: Sequence[tuple[TrialRecord, TrialMetrics]]) -> Path:
    scenes = _present([m.scene for _, m in pairs], SCENES)
    fig = Figure(figsize=(6.5 * len(scenes), 4.8), layout="constrained")
    axes = fig.subplots(1, len(scenes), squeeze=False, sharey=True)[0]
    for ax, scene in zip(axes, scenes, strict=True):
        for method in FORCE_METHODS:
            rep = _representative(pairs, method, scene)
            if rep is None:
                continue
            rec, met = rep
            t_end = met.t_settle_s if met.t_settle_s is not None else float(rec.t[-1])
            sel = (rec.t >= met.t_start_s) & (rec.t <= t_end)
            ax.plot(rec.t[sel] - met.t_start_s, rec.force_norm[sel], color=_color(method),
                    lw=1.3, label=f"{method} (seed {rec.seed}, mean {met.force_mean_n:.1f} N)")
        ax.set_title(_scene_title(scene))
        ax.set_xlabel("time since the robot's first motion [s]")
        ax.set_ylabel("end-effector force norm [N]")
        ax.grid(alpha=0.3)
        if ax.has_data():
            ax.legend(loc="upper right")
    peaks = [float(np.max(ln.get_ydata())) for ax in axes for ln in ax.lines]
    axes[0].set_ylim(0.0, 1.35 * max(peaks, default=1.0))  # room for the legends (y shared)
    fig.suptitle("End-effector force norm until settling (one representative trial per method)")
    return _save(fig, path)


def _plot_time_to_distance(path: Path, cells: Sequence[CellSummary]) -> Path:
    scenes = _present([c.scene for c in cells], SCENES)
    distances = sorted({d for c in cells for d in c.time_to_within_s}, reverse=True)
    grids = {}
    for scene in scenes:
        rows = [c for c in cells if c.scene == scene]
        grid = np.array(
            [[np.nan if (v := c.time_to_within_s.get(d)) is None else v for d in distances]
             for c in rows]
        )
        grids[scene] = ([c.method for c in rows], grid)
    finite = [g[np.isfinite(g)] for _, g in grids.values()]
    vmax = max((float(f.max()) for f in finite if f.size), default=1.0)
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    fig = Figure(figsize=(1.0 + 5.5 * len(scenes), 4.6), layout="constrained")
    axes = fig.subplots(1, len(scenes), squeeze=False)[0]
    im = None
    for ax, scene in zip(axes, scenes, strict=True):
        methods, grid = grids[scene]
        im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto")
        for (i, j), v in np.ndenumerate(grid):
            dark = np.isfinite(v) and v < 0.6 * vmax
            ax.text(j, i, "n/a" if not np.isfinite(v) else f"{v:.1f}", ha="center", va="center",
                    color="white" if dark else "black", fontsize=10)
        ax.set_xticks(range(len(distances)), [f"{d:g}" for d in distances])
        ax.set_yticks(range(len(methods)), methods)
        ax.set_xlabel("distance to the goal [m]")
        ax.set_title(_scene_title(scene))
    if im is not None:
        fig.colorbar(im, ax=list(axes), label="average time to come within the distance [s]")
    fig.suptitle("Average time from the robot's first motion to come within a distance of the goal")
    return _save(fig, path)


def _obstacle_box(run_info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    obstacle = run_info.get("obstacle")
    if obstacle is None:
        return None
    try:
        center = np.asarray(obstacle["center"], dtype=float).reshape(3)
        size = np.asarray(obstacle["size"], dtype=float).reshape(3)
    except (KeyError, TypeError, ValueError) as exc:
        raise ReportError(
            f"run_info['obstacle'] must be {{'center': [x, y, z], 'size': [sx, sy, sz]}} [m], "
            f"got {obstacle!r}"
        ) from exc
    return center, size


def _plot_paths(
    path: Path, pairs: Sequence[tuple[TrialRecord, TrialMetrics]], run_info: dict[str, Any]
) -> Path:
    scenes = _present([m.scene for _, m in pairs], SCENES)
    scene = "obstacle" if "obstacle" in scenes else scenes[0]
    methods = _present([m.method for _, m in pairs if m.scene == scene], METHODS)
    fig = Figure(figsize=(13.0, 6.0), layout="constrained")
    top, side = fig.subplots(1, 2)
    box = _obstacle_box(run_info) if scene == "obstacle" else None
    starts, goal = [], None
    for method in methods:
        rep = _representative(pairs, method, scene)
        if rep is None:
            continue
        rec, _ = rep
        starts.append(rec.tcp[0])
        goal = rec.goal
        for ax, k in ((top, 1), (side, 2)):
            ax.plot(rec.tcp[:, 0], rec.tcp[:, k], color=_color(method), lw=1.8, alpha=0.85,
                    label=f"{method} (seed {rec.seed})")
    pick = np.asarray(run_info["pick"], dtype=float) if "pick" in run_info else None
    if pick is None and starts:
        pick = np.mean(starts, axis=0)
    for ax, k, name in ((top, 1, "y"), (side, 2, "z")):
        if box is not None:
            center, size = box
            ax.add_patch(Rectangle((center[0] - size[0] / 2, center[k] - size[k] / 2),
                                   size[0], size[k], facecolor="0.6", edgecolor="0.2",
                                   hatch="xx", alpha=0.6, label="obstacle"))
        if pick is not None:
            ax.plot(pick[0], pick[k], "o", ms=11, color="black", mfc="white", mew=2, label="pick")
        if goal is not None:
            ax.plot(goal[0], goal[k], "*", ms=18, color="gold", mec="black", label="goal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel(f"{name} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    top.set_title("Top view (x-y)")
    side.set_title("Side view (x-z)")
    if box is not None:
        lo, hi = box[0][1] - box[1][1] / 2, box[0][1] + box[1][1] / 2
        side.set_title(f"Side view (x-z); obstacle at y = {lo:.2f} to {hi:.2f} m")
    handles, labels = top.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right center")
    fig.suptitle(f"Example TCP paths, {_scene_title(scene).lower()} (one trial per method)")
    return _save(fig, path)


def _ratio(sim: float | None, paper: float | None) -> float | None:
    return None if sim is None or paper is None or paper == 0.0 else sim / paper


def _pm(mean: float | None, std: float | None, digits: int) -> str:
    return "n/a" if mean is None else f"{mean:.{digits}f} ± {std or 0.0:.{digits}f}"


def _speech_lines(metrics: Sequence[TrialMetrics]) -> list[str]:
    """Recognition accuracy and delays per cell, when the operators spoke real audio."""
    spoken = [m for m in metrics if m.extra.get("speech_utterances")]
    if not spoken:
        return []
    lines = [
        "",
        "## Speech recognition (operators speaking through the real recogniser)",
        "",
        "Per cell, summed over its trials; delay = end of speech to the command reaching the "
        "controller node (endpointer decision + recogniser latency), mean (max).",
        "",
        "| Method | Scene | Utterances | Exact | Wrong | Not understood | Asked back "
        "| Delay [s] | Recogniser latency [ms] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for method, scene in sorted({(m.method, m.scene) for m in spoken},
                                key=lambda k: cell_key(*k)):
        cell = [m.extra for m in spoken if (m.method, m.scene) == (method, scene)]
        n = sum(e["speech_utterances"] for e in cell)
        total = {k: sum(e[k] for e in cell) for k in
                 ("speech_exact", "speech_wrong", "speech_rejected", "speech_asked")}
        delay = sum(e["speech_delay_mean_s"] * e["speech_utterances"] for e in cell) / n
        latency = sum(e["speech_latency_mean_ms"] * e["speech_utterances"] for e in cell) / n
        lines.append(
            f"| {method} | {scene} | {n:.0f} | {total['speech_exact']:.0f} "
            f"({100 * total['speech_exact'] / n:.0f} %) | {total['speech_wrong']:.0f} "
            f"| {total['speech_rejected']:.0f} | {total['speech_asked']:.0f} "
            f"| {delay:.2f} ({max(e['speech_delay_max_s'] for e in cell):.2f}) "
            f"| {latency:.1f} |")
    return lines


def _step_lines(metrics: Sequence[TrialMetrics]) -> list[str]:
    """Per cell, the robot-led moves (voice steps, predefined segments): how many ended by
    their timeout instead of their tolerance, and how far from their goals they ended."""
    moved = [m for m in metrics if m.step_residuals_mm]
    if not moved:
        return []
    lines = [
        "",
        "## Robot-led moves",
        "",
        "Per cell, summed over its trials: moves that waited out their timeout instead of "
        "ending within the controller's tolerance, and the TCP's distance from each move's "
        "goal at its end (results.json: steps_timed_out, step_residuals_mm per trial).",
        "",
        "| Method | Scene | Moves | Timed out | Residual mean [mm] | Residual max [mm] |",
        "|---|---|---|---|---|---|",
    ]
    for method, scene in sorted({(m.method, m.scene) for m in moved},
                                key=lambda k: cell_key(*k)):
        cell = [m for m in moved if (m.method, m.scene) == (method, scene)]
        residuals = [r for m in cell for r in m.step_residuals_mm]
        lines.append(
            f"| {method} | {scene} | {len(residuals)} | {sum(m.steps_timed_out for m in cell)} "
            f"| {np.mean(residuals):.2f} | {max(residuals):.2f} |")
    return lines


def _markdown(
    cells: Sequence[CellSummary],
    metrics: Sequence[TrialMetrics],
    paper: PaperTable,
    checks: Sequence[OrderingCheck],
    run_info: dict[str, Any],
    figures: dict[str, Path],
) -> str:
    sim = {(c.method, c.scene): c for c in cells}
    keys = sorted(set(sim) | set(paper), key=lambda k: cell_key(*k))
    reps = sorted({c.n for c in cells})
    versions = run_info.get("versions") or {}
    lines = [
        "# comanip experiment report",
        "",
        "## What was run",
        "",
        f"- Methods: {', '.join(_present([c.method for c in cells], METHODS))}",
        f"- Scenes: {', '.join(_present([c.scene for c in cells], SCENES))}",
        f"- Repetitions per cell: {'/'.join(map(str, reps))} ({len(metrics)} trials)",
        f"- Seed: {run_info.get('seed', 'n/a')}",
        f"- Wall time: {_fmt(run_info.get('wall_time_s'), 4)} s",
        f"- Real-time factor: {_fmt(run_info.get('real_time_factor'))} per process, trial time"
        f" over the whole call; stepping alone "
        f"{_fmt(run_info.get('stepping_real_time_factor'))}",
        f"- Versions: {', '.join(f'{k} {v}' for k, v in versions.items()) or 'n/a'}",
    ]
    if "config" in run_info:
        lines.append("- Config: every effective value in results.json, run.config")
    shown = {"seed", "wall_time_s", "real_time_factor", "stepping_real_time_factor", "versions",
             "config", "calibration"}
    lines += [f"- {k}: {json.dumps(_jsonable(v))}" for k, v in run_info.items() if k not in shown]
    lines += [
        "",
        "## Table I: simulation vs paper",
        "",
        "Simulation: mean ± sample std over the cell's trials; ratio = simulation / paper.",
        "",
        "| Method | Scene | Time sim [s] | Time paper [s] | Time ratio "
        "| Path sim [m] | Path paper [m] | Path ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    disagree = []
    for key in keys:
        c, p = sim.get(key), paper.get(key)
        t_sim, p_sim = (c.time_s, c.path_m) if c else (None, None)
        t_pap, p_pap = p if p else (None, None)
        tr, pr = _ratio(t_sim, t_pap), _ratio(p_sim, p_pap)
        lines.append(
            f"| {key[0]} | {key[1]} | {_pm(t_sim, c.time_std_s if c else None, 1)} "
            f"| {_fmt(t_pap, 1, 'f')} | {_fmt(tr, 2, 'f')} "
            f"| {_pm(p_sim, c.path_std_m if c else None, 2)} "
            f"| {_fmt(p_pap, 2, 'f')} | {_fmt(pr, 2, 'f')} |"
        )
        if p is None:
            continue
        both = (("time", t_sim, t_pap, tr, "s"), ("path", p_sim, p_pap, pr, "m"))
        for what, s, pv, r, unit in both:
            if s is None:
                done = f"{c.n_success}/{c.n} succeeded" if c else "not run"
                disagree.append(f"- {key[0]} / {key[1]}: no simulated {what} ({done})")
            elif r is not None and abs(r - 1.0) > DISAGREE_FRACTION:
                disagree.append(
                    f"- {key[0]} / {key[1]}: {what} {s:.3g} {unit} vs paper {pv:.3g} {unit} "
                    f"(ratio {r:.2f}, {100 * (r - 1):+.0f} %)"
                )
    lines += [
        "",
        "## Other metrics",
        "",
        "Means over the cell's trials; force over the timing window (first motion to settling).",
        "",
        "| Method | Scene | Success | Force mean [N] | Force peak [N] | Commands "
        "| Obstacle contacts | Peak ply strain | Placement error [mm] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {c.method} | {c.scene} | {c.n_success}/{c.n} | {c.force_mean_n:.2f} "
        f"| {c.force_peak_n:.2f} | {c.n_commands:.1f} | {c.obstacle_contacts:.1f} "
        f"| {c.peak_ply_strain:.3g} | {1000 * c.placement_error_m:.1f} |"
        for c in cells
    ]
    calibration = run_info.get("calibration")
    lines += validation_lines(validation_rows(metrics, paper, calibration), calibration)
    lines += _step_lines(metrics)
    lines += _speech_lines(metrics)
    held = sum(ch.holds for ch in checks)
    lines += ["", "## Orderings the paper reports", "", f"{held} of {len(checks)} hold.", ""]
    lines += [f"- [{'x' if ch.holds else ' '}] {ch.name}: {ch.detail}" for ch in checks]
    lines += [
        "",
        "## Where the simulation disagrees with the paper",
        "",
        f"Cells whose time or path is more than {100 * DISAGREE_FRACTION:.0f} % from Table I:",
        "",
    ]
    lines += disagree or ["- None: every cell is within 25 % of the paper in time and path."]
    failed = [m for m in metrics if not m.success]
    lines += ["", "## Failed trials", ""]
    lines += [f"- {m.method} / {m.scene} / seed {m.seed}: {m.failure_reason}" for m in failed]
    lines += [] if failed else ["- None."]
    captions = {
        "table1": "Table I: simulation (solid) vs paper (hatched)",
        "fig7_force": "Fig. 7: end-effector force norm",
        "fig8a_time_to_distance": "Fig. 8a: average time to come within a distance of the goal",
        "fig8b_paths": "Fig. 8b: example paths around the obstacle",
    }
    lines += ["", "## Figures", ""]
    for name, fig_path in figures.items():
        lines += [f"### {captions[name]}", "", f"![{captions[name]}]({fig_path.name})", ""]
    return "\n".join(lines)


def write_report(
    out_dir: str | Path,
    records: Sequence[TrialRecord],
    metrics: Sequence[TrialMetrics],
    *,
    paper_table_path: str | Path | None = None,
    run_info: dict[str, Any],
) -> dict[str, Path]:
    """Write results.json, report.md and the four figures into out_dir; return their paths."""
    if len(records) != len(metrics) or not records:
        raise ReportError(
            f"need one metrics per record and at least one, got {len(records)} records "
            f"and {len(metrics)} metrics"
        )
    for i, (r, m) in enumerate(zip(records, metrics, strict=True)):
        if (r.method, r.scene, r.seed) != (m.method, m.scene, m.seed):
            raise ReportError(
                f"records[{i}] is {r.method}/{r.scene}/seed {r.seed} but metrics[{i}] is "
                f"{m.method}/{m.scene}/seed {m.seed}"
            )
    _obstacle_box(run_info)  # a malformed obstacle fails before anything is written
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paper = load_paper_table(paper_table_path)
    cells = aggregate(metrics)
    checks = check_orderings(cells)
    pairs = list(zip(records, metrics, strict=True))
    paths = {"results": out / "results.json", "report": out / "report.md"}
    results = {
        "trials": [m.to_json() for m in metrics],
        "cells": [c.to_json() for c in cells],
        "validation": validation_rows(metrics, paper, run_info.get("calibration")),
        "run": run_info,
    }
    paths["results"].write_text(json.dumps(_jsonable(results), indent=1, allow_nan=False) + "\n")
    with matplotlib.rc_context(_RC):
        figures = {
            "table1": _plot_table1(out / "table1.png", cells, paper),
            "fig7_force": _plot_force(out / "fig7_force.png", pairs),
            "fig8a_time_to_distance": _plot_time_to_distance(
                out / "fig8a_time_to_distance.png", cells
            ),
            "fig8b_paths": _plot_paths(out / "fig8b_paths.png", pairs, run_info),
        }
    paths["report"].write_text(_markdown(cells, metrics, paper, checks, run_info, figures) + "\n")
    return {**paths, **figures}
