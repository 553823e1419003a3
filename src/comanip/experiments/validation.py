"""Fitted and held-out cells: each cell's time and path against the paper, with an
across-seed interval, and whether it is inside the calibration's bands.

A cell is *fitted* when its scene was one `comanip calibrate` fitted (run.calibration's
cells) and its method has a fitted parameter; *held out* when its scene was not fitted (the
obstacle scene, predicted with no refit); *predicted* otherwise (predefined, which has no
parameter). Intervals: a percentile bootstrap of the mean over the cell's trials.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from comanip.experiments.metrics import TrialMetrics, cell_key

PaperTable = Mapping[tuple[str, str], tuple[float, float]]

# The bands: (time, path) as a largest fraction off the paper.
BANDS = {"fitted": (0.10, 0.15), "held out": (0.20, 0.15), "predicted": (0.20, 0.15)}
BOOTSTRAP_RESAMPLES = 2000
INTERVAL = 0.95


def cell_role(method: str, scene: str, calibration: Mapping[str, Any] | None) -> str:
    """fitted, held out or predicted (see the module's docstring)."""
    if not calibration:
        return "predicted"
    if scene not in calibration.get("cells", ()):
        return "held out"
    return "fitted" if method in calibration.get("methods", ()) else "predicted"


def bootstrap_interval(values: Sequence[float], seed: int = 0) -> tuple[float, float]:
    """The INTERVAL percentile bootstrap interval of the mean of `values`."""
    x = np.asarray(values, dtype=np.float64)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (BOOTSTRAP_RESAMPLES, len(x)))].mean(axis=1)
    tail = 100 * (1 - INTERVAL) / 2
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def validation_rows(metrics: Sequence[TrialMetrics], paper: PaperTable,
                    calibration: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    """One row per simulated cell with a paper value: role, ratios and intervals, and
    whether time and path are inside the role's bands (None: a trial did not settle)."""
    by_cell: dict[tuple[str, str], list[TrialMetrics]] = {}
    for m in metrics:
        by_cell.setdefault((m.method, m.scene), []).append(m)
    rows = []
    for key in sorted(by_cell, key=lambda k: cell_key(*k)):
        if key not in paper:
            continue
        trials, (t_paper, p_paper) = by_cell[key], paper[key]
        role = cell_role(*key, calibration)
        time_band, path_band = BANDS[role]
        row: dict[str, Any] = {"method": key[0], "scene": key[1], "role": role,
                               "time_band": time_band, "path_band": path_band}
        times = [m.time_s for m in trials if m.success and m.time_s is not None]
        paths = [m.path_m for m in trials]
        for what, values, ref, band in (("time", times, t_paper, time_band),
                                        ("path", paths, p_paper, path_band)):
            if len(values) < len(trials):
                row.update({f"{what}_ratio": None, f"{what}_interval": None,
                            f"{what}_in_band": None})
                continue
            ratio = float(np.mean(values)) / ref
            lo, hi = bootstrap_interval(values)
            # Unrounded: the report rounds once, as Table I does (a ratio rounded to 3
            # digits here and to 2 there read 1.06 where Table I said 1.07).
            row.update({f"{what}_ratio": ratio, f"{what}_interval": [lo / ref, hi / ref],
                        f"{what}_in_band": bool(abs(ratio - 1.0) <= band)})
        rows.append(row)
    return rows


def validation_lines(rows: Sequence[Mapping[str, Any]],
                     calibration: Mapping[str, Any] | None) -> list[str]:
    """The report's section."""
    lines = ["", "## Calibration: fitted and held-out cells", ""]
    if calibration:
        lines += [
            f"The operator's pace parameters were fitted by `{calibration.get('command')}` "
            f"(seed {calibration.get('seed')}, {calibration.get('date')}) on the "
            f"{', '.join(calibration.get('cells', ()))} cells of "
            f"{', '.join(calibration.get('methods', ()))}; the other scene is predicted "
            "with no refit. Ratio = simulation / paper, with the 95 % bootstrap interval "
            "of the mean over the cell's trials. Bands: "
            + "; ".join(f"{role} time ±{100 * t:.0f} %, path ±{100 * p:.0f} %"
                        for role, (t, p) in BANDS.items()) + ".", ""]
    else:
        lines += ["No calibration is on record for this run.", ""]
    lines += ["| Method | Scene | Role | Time ratio [95 % interval] | In band "
              "| Path ratio [95 % interval] | In band |", "|---|---|---|---|---|---|---|"]

    def cell(row: Mapping[str, Any], what: str) -> str:
        ratio, interval, ok = (row[f"{what}_ratio"], row[f"{what}_interval"],
                               row[f"{what}_in_band"])
        if ratio is None:
            return "n/a (a trial did not settle) | n/a"
        return f"{ratio:.2f} [{interval[0]:.2f}, {interval[1]:.2f}] | {'yes' if ok else 'no'}"

    lines += [f"| {r['method']} | {r['scene']} | {r['role']} | {cell(r, 'time')} "
              f"| {cell(r, 'path')} |" for r in rows]
    for role in ("fitted", "held out"):
        mine = [r for r in rows if r["role"] == role]
        if mine:
            ok = sum(bool(r["time_in_band"]) and bool(r["path_in_band"]) for r in mine)
            lines.append(f"\n{role.capitalize()} cells inside both bands: {ok} of {len(mine)}.")
    return lines
