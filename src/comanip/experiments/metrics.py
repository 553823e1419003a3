"""Trial metrics as the paper's section V measures them, and their per-cell summary.

Pure functions of sampled arrays: times [s], positions [m], forces [N]. The paper times
a trial "from the moment the robot starts moving until it reaches and stabilizes at the
final placement point"; `compute_trial_metrics` does the same with `settle_time`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comanip.errors import ComanipError
from comanip.experiments.record import TrialRecord
from comanip.sim.workcell.config import SCENES

Array = NDArray[np.float64]

# Fig. 8a's distance tolerances around the goal [m].
DISTANCES_M: tuple[float, ...] = (0.5, 0.4, 0.3, 0.2, 0.1, 0.05)
# The paper's methods, in its order (SCENES: its scenes, the workcell's); others sort after.
METHODS: tuple[str, ...] = ("compliance", "voice", "wrist", "predefined", "hybrid")

SETTLE_RADIUS_M = 0.02
SETTLE_SPEED_MPS = 0.01
SETTLE_HOLD_S = 0.5
# Speed is the mean velocity over a centred window this long [s]: at 100 Hz that keeps
# 0.2 mm of position noise near 3 mm/s instead of 30 mm/s for a one-sample difference.
SPEED_WINDOW_S = 0.2
# Path steps shorter than this [m] are merged, so position noise (sigma 0.5 mm: +1.6 %
# instead of +90 %) is not counted as path; a 5 cm radius arc loses 0.04 %.
PATH_DEADBAND_M = 0.005


class MetricsError(ComanipError, ValueError):
    """A metrics input has the wrong shape, an empty time window or inconsistent lists."""


class ForceStats(NamedTuple):
    """Time-weighted mean and peak of the force norm over a window [N]."""

    mean_n: float
    peak_n: float


def _times(t: ArrayLike) -> Array:
    arr = np.asarray(t, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] < 2:
        raise MetricsError(f"`t` must have shape (N,) with N >= 2, got {arr.shape}")
    return arr


def _points(p: ArrayLike, n: int, name: str = "tcp") -> Array:
    arr = np.asarray(p, dtype=np.float64)
    if arr.shape != (n, 3):
        raise MetricsError(f"`{name}` must have shape ({n}, 3), got {arr.shape}")
    return arr


def _goal(goal: ArrayLike) -> Array:
    arr = np.asarray(goal, dtype=np.float64)
    if arr.shape != (3,):
        raise MetricsError(f"`goal` must have shape (3,), got {arr.shape}")
    return arr


def _interp_rows(t: Array, values: Array, tq: Array) -> Array:
    """Linear interpolation of each column of `values` (N, k) at times `tq`."""
    return np.stack([np.interp(tq, t, values[:, j]) for j in range(values.shape[1])], axis=-1)


def _window(t: Array, t0: float, t1: float) -> Array:
    """Sample times inside [t0, t1] with the ends (clamped to the record) added."""
    if not (math.isfinite(t0) and math.isfinite(t1)) or t1 < t0:
        raise MetricsError(f"time window must satisfy t0 <= t1, got t0={t0}, t1={t1}")
    a, b = max(t0, float(t[0])), min(t1, float(t[-1]))
    b = max(a, b)
    return np.concatenate(([a], t[(t > a) & (t < b)], [b]))


def first_motion_time(t: ArrayLike, tcp: ArrayLike, radius_m: float = SETTLE_RADIUS_M,
                      rest_speed_mps: float = SETTLE_SPEED_MPS) -> float | None:
    """When the robot starts moving [s]: the start of the movement that first takes the TCP
    more than `radius_m` from where it started (the last moment before that exit at which
    it was slower than `rest_speed_mps`), or None if it never leaves.

    The same radius and speed as the settle test, so a trial runs from leaving the start
    as the goal is reached. A plain distance threshold of a few millimetres is tripped
    instead by the slow creep of a compliant arm under the ply's pull before anyone moves
    it (13 mm in 4 s at the wrist method's stiffness), which is not the robot starting to
    move and, being slow, makes the start time hang on how far it creeps."""
    tt = _times(t)
    p = _points(tcp, tt.shape[0])
    outside = np.linalg.norm(p - p[0], axis=1) > radius_m
    if not outside.any():
        return None
    exit_index = int(np.argmax(outside))
    resting = np.flatnonzero(tcp_speed(tt, p)[:exit_index + 1] < rest_speed_mps)
    return float(tt[resting[-1]]) if resting.size else float(tt[0])


def tcp_speed(t: ArrayLike, tcp: ArrayLike, window_s: float = SPEED_WINDOW_S) -> Array:
    """TCP speed [m/s]: mean velocity over a centred `window_s` [s] (shortened at the ends)."""
    tt = _times(t)
    p = _points(tcp, tt.shape[0])
    lo = np.maximum(tt - window_s / 2.0, tt[0])
    hi = np.minimum(tt + window_s / 2.0, tt[-1])
    span = np.maximum(hi - lo, 1e-12)
    return np.linalg.norm(_interp_rows(tt, p, hi) - _interp_rows(tt, p, lo), axis=1) / span


def settle_time(
    t: ArrayLike,
    tcp: ArrayLike,
    goal: ArrayLike,
    radius_m: float = SETTLE_RADIUS_M,
    speed_mps: float = SETTLE_SPEED_MPS,
    hold_s: float = SETTLE_HOLD_S,
) -> float | None:
    """Start [s] of the first `hold_s` window within `radius_m` of goal, slower than `speed_mps`."""
    # None if there is no such window before the record ends.
    tt = _times(t)
    p = _points(tcp, tt.shape[0])
    ok = (np.linalg.norm(p - _goal(goal), axis=1) <= radius_m) & (
        tcp_speed(tt, p) < speed_mps
    )
    # Runs of consecutive good samples; the earliest window in a run starts at its start.
    edges = np.diff(np.concatenate(([0], ok.astype(np.int8), [0])))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if tt[stop - 1] - tt[start] >= hold_s - 1e-9:
            return float(tt[start])
    return None


def settled_by_end(t: Sequence[float], tcp: Sequence[ArrayLike], goal: ArrayLike,
                   tail: int) -> bool:
    """Whether a growing record has settled at the goal, as `settle_time` on the whole record
    says, with its hold window and speeds complete; only the last `tail` samples are looked
    at unless the whole record must decide (a live check, run every few ticks)."""
    if len(t) < 3:
        return False
    tt = np.array(t[-tail:])
    start = settle_time(tt, np.array(tcp[-tail:]), goal)
    if start is None or tt[-1] < start + SETTLE_HOLD_S + SPEED_WINDOW_S:
        return False
    if start < tt[0] + SPEED_WINDOW_S / 2:
        # The run begins where the tail does, whose first speeds are taken over a shortened
        # span (they can be slow only there): the whole record decides.
        return settle_time(np.array(t), np.array(tcp), goal) is not None
    return True


def path_length(
    tcp: ArrayLike, t: ArrayLike, t0: float, t1: float, deadband_m: float = 0.0
) -> float:
    """Length [m] of the TCP polyline between t0 and t1 [s], steps under `deadband_m` merged.

    With deadband 0 this is the plain polyline, which counts sensor noise as path (0.2 mm
    at 100 Hz adds ~8 % at 0.1 m/s); a deadband of a few noise sigmas removes that.
    """
    tt = _times(t)
    pts = _interp_rows(tt, _points(tcp, tt.shape[0]), _window(tt, t0, t1))
    if deadband_m <= 0.0:
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
    total, anchor = 0.0, pts[0]
    for p in pts[1:]:
        step = float(np.linalg.norm(p - anchor))
        if step > deadband_m:
            total, anchor = total + step, p
    return total + float(np.linalg.norm(pts[-1] - anchor))


def time_to_within(
    t: ArrayLike,
    tcp: ArrayLike,
    goal: ArrayLike,
    distances: Sequence[float] = DISTANCES_M,
    t0: float = 0.0,
) -> dict[float, float | None]:
    """For each distance [m], the first time [s] after t0, relative to t0, within it of goal."""
    tt = _times(t)
    dist = np.linalg.norm(_points(tcp, tt.shape[0]) - _goal(goal), axis=1)
    after = tt >= t0
    out: dict[float, float | None] = {}
    for d in distances:
        hit = after & (dist <= d)
        out[float(d)] = float(tt[np.argmax(hit)] - t0) if hit.any() else None
    return out


def force_stats(t: ArrayLike, force_norm: ArrayLike, t0: float, t1: float) -> ForceStats:
    """Time-weighted (trapezoid) mean and peak of the force norm [N] over [t0, t1] [s]."""
    tt = _times(t)
    f = np.asarray(force_norm, dtype=np.float64)
    if f.shape != tt.shape:
        raise MetricsError(f"`force_norm` must have shape {tt.shape}, got {f.shape}")
    times = _window(tt, t0, t1)
    fw = np.interp(times, tt, f)
    span = times[-1] - times[0]
    mean = float(np.sum((fw[1:] + fw[:-1]) * np.diff(times)) / (2.0 * span)) if span > 0 else fw[0]
    return ForceStats(mean_n=float(mean), peak_n=float(fw.max()))


@dataclass(frozen=True)
class TrialMetrics:
    """One trial's numbers: lengths [m], forces [N], times [s] (t_*_s from the trial start,
    time_s and time_to_within_s from the robot's first motion; steps_timed_out and
    step_residuals_mm: the robot-led moves that ended by their timeout, and how far [mm]
    from its goal each move ended)."""

    method: str
    scene: str
    seed: int
    success: bool
    failure_reason: str | None
    t_start_s: float
    t_settle_s: float | None
    time_s: float | None
    path_m: float
    force_mean_n: float
    force_peak_n: float
    time_to_within_s: dict[float, float | None]
    n_commands: int
    obstacle_contacts: int
    peak_ply_strain: float
    placement_error_m: float
    extra: dict[str, float] = field(default_factory=dict)
    steps_timed_out: int = 0
    step_residuals_mm: list[float] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A JSON-compatible dict; distances become keys like "0.05"."""
        d = asdict(self)
        d["time_to_within_s"] = {f"{k:g}": v for k, v in self.time_to_within_s.items()}
        return d

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrialMetrics:
        """Rebuild from `to_json()` output."""
        d = dict(data)
        d["time_to_within_s"] = {float(k): v for k, v in d["time_to_within_s"].items()}
        return cls(**d)


def compute_trial_metrics(
    record: TrialRecord, distances: Sequence[float] = DISTANCES_M
) -> TrialMetrics:
    """Metrics of one trial; it succeeds if the runner saw no failure and the TCP settled."""
    t, tcp, goal = record.t, record.tcp, record.goal
    t_start = record.t_motion_start
    if t_start is None:
        t_start = first_motion_time(t, tcp)
    dist = np.linalg.norm(tcp - goal, axis=1)
    reason = record.failure_reason
    if t_start is None:
        t_start, t_settle = float(t[0]), None
        reason = reason or "the robot never moved (TCP stayed within 5 mm of its start)"
    else:
        # Only a settle after the first motion counts (not a start that is already there).
        after = t >= t_start
        t_settle = settle_time(t[after], tcp[after], goal) if after.sum() >= 2 else None
    if t_settle is None and reason is None:
        reason = (
            f"did not settle within {SETTLE_RADIUS_M * 100:g} cm of the goal by "
            f"t={t[-1]:.1f} s (closest {dist.min():.3f} m)"
        )
    t_end = float(t[-1]) if t_settle is None else t_settle
    forces = force_stats(t, record.force_norm, t_start, t_end)
    at_end = np.interp(t_end, t, dist)
    return TrialMetrics(
        method=record.method,
        scene=record.scene,
        seed=record.seed,
        success=reason is None,
        failure_reason=reason,
        t_start_s=float(t_start),
        t_settle_s=t_settle,
        time_s=None if t_settle is None else t_settle - t_start,
        path_m=path_length(tcp, t, t_start, t_end, PATH_DEADBAND_M),
        force_mean_n=forces.mean_n,
        force_peak_n=forces.peak_n,
        time_to_within_s=time_to_within(t, tcp, goal, distances, t0=t_start),
        n_commands=record.n_commands,
        obstacle_contacts=record.obstacle_contacts,
        peak_ply_strain=record.peak_ply_strain,
        placement_error_m=float(at_end),
        extra=dict(record.extra),
        steps_timed_out=sum(status == "timeout" for status, _ in record.steps),
        step_residuals_mm=[round(1000.0 * r, 3) for _, r in record.steps],
    )


@dataclass(frozen=True)
class CellSummary:
    """Mean (and sample std) over the n trials of one (method, scene) cell.

    A quantity missing for any trial of the cell (time_s of a trial that never settled,
    a distance never reached) makes the cell's value None rather than a biased mean.
    """

    method: str
    scene: str
    n: int
    n_success: int
    success: bool
    time_s: float | None
    time_std_s: float | None
    path_m: float
    path_std_m: float
    force_mean_n: float
    force_mean_std_n: float
    force_peak_n: float
    force_peak_std_n: float
    time_to_within_s: dict[float, float | None]
    n_commands: float
    obstacle_contacts: float
    peak_ply_strain: float
    placement_error_m: float

    def to_json(self) -> dict[str, Any]:
        """The results.json cell: means at the top, sample stds under "std"."""
        return {
            "method": self.method,
            "scene": self.scene,
            "n": self.n,
            "n_success": self.n_success,
            "success": self.success,
            "time_s": self.time_s,
            "path_m": self.path_m,
            "force_mean_n": self.force_mean_n,
            "force_peak_n": self.force_peak_n,
            "std": {
                "time_s": self.time_std_s,
                "path_m": self.path_std_m,
                "force_mean_n": self.force_mean_std_n,
                "force_peak_n": self.force_peak_std_n,
            },
            "time_to_within_s": {f"{k:g}": v for k, v in self.time_to_within_s.items()},
            "n_commands": self.n_commands,
            "obstacle_contacts": self.obstacle_contacts,
            "peak_ply_strain": self.peak_ply_strain,
            "placement_error_m": self.placement_error_m,
        }


def _mean_std(values: Iterable[float | None]) -> tuple[float | None, float | None]:
    """Mean and sample std (0 for one value); None if any value is None."""
    vals = list(values)
    if not vals or any(v is None for v in vals):
        return None, None
    arr = np.asarray(vals, dtype=np.float64)
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0


def _mean_std_f(values: list[float]) -> tuple[float, float]:
    """Mean and sample std (0 for one value) of values that are always defined."""
    arr = np.asarray(values, dtype=np.float64)
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0


def _order(key: str, known: tuple[str, ...]) -> tuple[int, str]:
    return (known.index(key), "") if key in known else (len(known), key)


def cell_key(method: str, scene: str) -> tuple[tuple[int, str], tuple[int, str]]:
    """Sort key putting methods and scenes in the paper's order, unknown ones after."""
    return _order(method, METHODS), _order(scene, SCENES)


def aggregate(metrics_list: Sequence[TrialMetrics]) -> list[CellSummary]:
    """One CellSummary per (method, scene), in the paper's order."""
    groups: dict[tuple[str, str], list[TrialMetrics]] = {}
    for m in metrics_list:
        groups.setdefault((m.method, m.scene), []).append(m)
    cells = []
    for (method, scene), ms in sorted(groups.items(), key=lambda kv: cell_key(*kv[0])):
        distances = sorted({d for m in ms for d in m.time_to_within_s}, reverse=True)
        t_mean, t_std = _mean_std(m.time_s for m in ms)
        p_mean, p_std = _mean_std_f([m.path_m for m in ms])
        fm_mean, fm_std = _mean_std_f([m.force_mean_n for m in ms])
        fp_mean, fp_std = _mean_std_f([m.force_peak_n for m in ms])
        n_success = sum(m.success for m in ms)
        cells.append(
            CellSummary(
                method=method,
                scene=scene,
                n=len(ms),
                n_success=n_success,
                success=n_success == len(ms),
                time_s=t_mean,
                time_std_s=t_std,
                path_m=p_mean,
                path_std_m=p_std,
                force_mean_n=fm_mean,
                force_mean_std_n=fm_std,
                force_peak_n=fp_mean,
                force_peak_std_n=fp_std,
                time_to_within_s={
                    d: _mean_std(m.time_to_within_s.get(d) for m in ms)[0] for d in distances
                },
                n_commands=float(np.mean([m.n_commands for m in ms])),
                obstacle_contacts=float(np.mean([m.obstacle_contacts for m in ms])),
                peak_ply_strain=float(np.mean([m.peak_ply_strain for m in ms])),
                placement_error_m=float(np.mean([m.placement_error_m for m in ms])),
            )
        )
    return cells
