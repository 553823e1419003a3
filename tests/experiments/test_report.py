"""The report on a synthetic 30-trial experiment: files, JSON schema, Markdown, figures."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from comanip.experiments.metrics import (
    METHODS,
    SCENES,
    CellSummary,
    TrialMetrics,
    aggregate,
    compute_trial_metrics,
)
from comanip.experiments.record import TrialRecord
from comanip.experiments.report import (
    ReportError,
    check_orderings,
    load_paper_table,
    write_report,
)

# The workcell's pick and goal TCP and the obstacle bar (config/workcell.yaml) [m].
PICK = np.array([0.174, -0.687, 0.073])
GOAL = np.array([0.643, -0.062, 0.157])
OBSTACLE = {"center": [0.4, -0.2, 0.138], "size": [0.4, 0.04, 0.04]}
# Simulated times [s]: near the paper's, except voice without obstacle (-30 %).
TIMES = {
    ("compliance", "no_obstacle"): 25.0, ("compliance", "obstacle"): 30.0,
    ("voice", "no_obstacle"): 45.0, ("voice", "obstacle"): 58.0,
    ("wrist", "no_obstacle"): 33.0, ("wrist", "obstacle"): 36.0,
    ("predefined", "no_obstacle"): 10.5, ("predefined", "obstacle"): 11.5,
    ("hybrid", "no_obstacle"): 35.0, ("hybrid", "obstacle"): 40.0,
}  # fmt: skip
FAILING = ("wrist", "obstacle", 2)  # stops 10 cm short of the goal
DT = 0.01


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def _along(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc-length fractions `s` of the polyline `points`."""
    cum = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))))
    return np.stack([np.interp(s * cum[-1], cum, points[:, k]) for k in range(3)], axis=1)


def _via(scene: str) -> np.ndarray:
    if scene == "obstacle":  # up and over the bar
        return np.array([PICK, [0.30, -0.45, 0.26], [0.55, -0.15, 0.26], GOAL])
    return np.array([PICK, [0.42, -0.38, 0.16], GOAL])


def _wobbly(points: np.ndarray, amp: float, waves: float) -> np.ndarray:
    """`points` resampled, with a smooth sideways wobble that vanishes at both ends."""
    dense = _along(points, np.linspace(0.0, 1.0, 200))
    u = np.linspace(0.0, 1.0, 200)[:, None]
    return dense + amp * np.sin(np.pi * u) * np.sin(2 * np.pi * waves * u) * [0.6, -0.6, 0.3]


def _steps(points: np.ndarray, step: float = 0.1) -> np.ndarray:
    """Axis-aligned 10 cm steps (z first, then y, then x) through the via points."""
    out = [points[0]]
    for target in points[1:]:
        for axis in (2, 1, 0):
            while abs(target[axis] - out[-1][axis]) > 1e-9:
                nxt = out[-1].copy()
                delta = target[axis] - nxt[axis]
                nxt[axis] += np.sign(delta) * min(step, abs(delta))
                out.append(nxt)
    return np.array(out)


def synthetic_trial(method: str, scene: str, seed: int) -> TrialRecord:
    """A plausible trial: 1 s still, the method's motion, 3 s holding at the end."""
    rng = np.random.default_rng(1000 * METHODS.index(method) + 10 * SCENES.index(scene) + seed)
    duration = TIMES[(method, scene)] * rng.uniform(0.95, 1.05)
    via = _via(scene)
    if (method, scene, seed) == FAILING:
        via[-1] = GOAL + [0.0, 0.1, 0.0]
    t = np.arange(0.0, 1.0 + duration + 3.0, DT)
    u = (t - 1.0) / duration
    events: list[tuple[float, str]] = [(0.5, f"say: start {method}")]
    if method in ("voice", "hybrid"):
        head = _along(via, np.linspace(0, 0.8, 100)) if method == "hybrid" else via[:1]
        corners = _steps(np.array([head[-1], via[-1]]) if method == "hybrid" else via)
        n = len(corners) - 1
        t_head = 0.5 if method == "hybrid" else 0.0
        tcp = _along(head, _min_jerk(u / t_head)) if t_head else np.tile(via[0], (t.size, 1))
        slot = (1.0 - t_head) / n
        for i in range(n):
            t_i = 1.0 + duration * (t_head + i * slot)
            events.append((t_i - 0.4, "say: move"))
            w = _min_jerk((t - t_i) / min(1.5, 0.8 * slot * duration))[:, None]
            tcp = np.where((t >= t_i)[:, None], corners[i] + w * (corners[i + 1] - corners[i]), tcp)
        if method == "hybrid":
            events.insert(1, (1.0 + 0.5 * duration, "mode: voice"))
    else:
        amp = {"compliance": 0.06, "wrist": 0.09, "predefined": 0.0}[method]
        tcp = _along(_wobbly(via, amp, rng.uniform(1.0, 2.0)), _min_jerk(u))
    tcp = tcp + rng.normal(0.0, 1e-4, tcp.shape)
    speed = np.linalg.norm(np.gradient(tcp, t, axis=0), axis=1)
    moving = (u > 0) & (u < 1)
    pull = {"compliance": 7.0, "hybrid": 3.0, "wrist": 1.0}.get(method, 0.5)
    force = 0.3 + moving * (pull * (1 + 0.3 * np.sin(2 * np.pi * 0.4 * t)) + 15 * speed)
    force = np.abs(force + rng.normal(0.0, 0.2, t.size))
    # One robot-led move per voice step, 1 mm short of its goal; the first step of voice
    # seed 0 without obstacle waits out its timeout 4.5 mm short.
    moves = sum(text == "say: move" for _, text in events) if method == "voice" else 0
    steps = [("finished", 0.001)] * moves
    if steps and (scene, seed) == ("no_obstacle", 0):
        steps[0] = ("timeout", 0.0045)
    return TrialRecord(
        method=method, scene=scene, seed=seed, goal=GOAL, t=t, tcp=tcp, force_norm=force,
        t_motion_start=1.0, events=events,
        obstacle_contacts=int(scene == "obstacle" and method == "wrist" and seed == 0),
        peak_ply_strain=float(rng.uniform(0.001, 0.004)), extra={"sim_time_s": float(t[-1])},
        steps=steps,
    )  # fmt: skip


def synthetic_experiment() -> tuple[list[TrialRecord], dict]:
    """The 5 x 2 x 3 matrix of synthetic trials and a run_info like the runner's."""
    records = [synthetic_trial(m, s, k) for m in METHODS for s in SCENES for k in range(3)]
    run_info = {
        "seed": 7, "wall_time_s": 123.4, "real_time_factor": 9.8,
        "versions": {"comanip": "0.1.0", "mujoco": "4.0.1"}, "obstacle": OBSTACLE,
        "pick": PICK.tolist(),
    }  # fmt: skip
    return records, run_info


@pytest.fixture(scope="module")
def experiment() -> tuple[list[TrialRecord], list[TrialMetrics], dict]:
    records, run_info = synthetic_experiment()
    return records, [compute_trial_metrics(r) for r in records], run_info


@pytest.fixture(scope="module")
def report(
    experiment: tuple[list[TrialRecord], list[TrialMetrics], dict],
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, Path]:
    records, metrics, run_info = experiment
    return write_report(tmp_path_factory.mktemp("report"), records, metrics, run_info=run_info)


def test_synthetic_trials_behave(experiment: tuple[list, list[TrialMetrics], dict]) -> None:
    _, metrics, _ = experiment
    by = {(m.method, m.scene, m.seed): m for m in metrics}
    assert [k for k, m in by.items() if not m.success] == [FAILING]
    assert by[("predefined", "no_obstacle", 0)].time_s == pytest.approx(10.5, rel=0.15)
    assert by[("voice", "obstacle", 1)].n_commands > 10


def test_writes_every_file(report: dict[str, Path]) -> None:
    assert set(report) == {"results", "report", "table1", "fig7_force",
                           "fig8a_time_to_distance", "fig8b_paths"}  # fmt: skip
    for path in report.values():
        assert path.is_file() and path.stat().st_size > 1000, path


def test_results_json_schema(report: dict[str, Path]) -> None:
    data = json.loads(report["results"].read_text())
    assert set(data) == {"trials", "cells", "validation", "run"}
    assert len(data["trials"]) == 30 and len(data["validation"]) == 10 and len(data["cells"]) == 10
    trial = data["trials"][0]
    assert {"method", "scene", "seed", "success", "time_s", "path_m", "force_mean_n",
            "force_peak_n", "time_to_within_s", "n_commands", "steps_timed_out",
            "step_residuals_mm"} <= set(trial)  # fmt: skip
    voice = [t for t in data["trials"] if t["method"] == "voice"]
    assert [t["steps_timed_out"] for t in voice] == [1, 0, 0, 0, 0, 0]
    assert voice[0]["step_residuals_mm"][:2] == [4.5, 1.0]
    assert all(t["step_residuals_mm"] == [] for t in data["trials"] if t["method"] != "voice")
    cell = data["cells"][0]
    assert set(cell) == {
        "method", "scene", "n", "n_success", "success", "time_s", "path_m", "force_mean_n",
        "force_peak_n", "std", "time_to_within_s", "n_commands", "obstacle_contacts",
        "peak_ply_strain", "placement_error_m",
    }  # fmt: skip
    assert set(cell["std"]) == {"time_s", "path_m", "force_mean_n", "force_peak_n"}
    assert set(cell["time_to_within_s"]) == {"0.5", "0.4", "0.3", "0.2", "0.1", "0.05"}
    assert data["run"]["real_time_factor"] == 9.8
    wrist_obs = next(c for c in data["cells"] if (c["method"], c["scene"]) == FAILING[:2])
    assert (wrist_obs["n_success"], wrist_obs["success"], wrist_obs["time_s"]) == (2, False, None)
    assert wrist_obs["time_to_within_s"]["0.05"] is None


def test_report_markdown(report: dict[str, Path]) -> None:
    md = report["report"].read_text()
    for text in ("30 trials", "Seed: 7", "Wall time: 123.4 s", "Real-time factor", "mujoco 4.0.1"):
        assert text in md
    # One Table I row per cell: simulation, paper and the ratio.
    row = next(line for line in md.splitlines() if line.startswith("| predefined | obstacle |"))
    assert "| 11.5 |" in row and "± " in row and row.count("|") == 9
    # Table I, the calibration's cells and the extra metrics.
    assert md.count("| compliance | no_obstacle |") == 3
    assert "- [x] no_obstacle: predefined fastest: predefined 9." in md
    assert (
        "- [x] obstacle: compliance faster than wrist: compliance 2" in md
        and "< wrist n/a (unsettled) s" in md
    )
    section = md.split("## Where the simulation disagrees with the paper")[1].split("##")[0]
    voice = r"- voice / no_obstacle: time 4\d\.\d s vs paper 64.7 s \(ratio 0.6\d, -3\d %\)"
    assert re.search(voice, section), section
    assert "wrist / obstacle: no simulated time (2/3 succeeded)" in section
    assert "predefined / obstacle" not in section
    assert "wrist / obstacle / seed 2: did not settle within 2 cm" in md
    # The robot-led moves: a row per cell that has any (only voice here), over its trials.
    moves = md.split("## Robot-led moves")[1].split("##")[0]
    rows = [line for line in moves.splitlines() if line.startswith("| voice |")]
    assert len(rows) == 2 and "| compliance |" not in moves
    n = 3 * len(_steps(_via("no_obstacle"))[1:])
    mean = (4.5 + (n - 1) * 1.0) / n
    assert rows[0] == f"| voice | no_obstacle | {n} | 1 | {mean:.2f} | 4.50 |"
    assert rows[1].split("|")[4] == " 0 "
    for name in ("table1", "fig7_force", "fig8a_time_to_distance", "fig8b_paths"):
        assert f"]({name}.png)" in md


@pytest.mark.parametrize("name", ["table1", "fig7_force", "fig8a_time_to_distance", "fig8b_paths"])
def test_figures_are_real_images(report: dict[str, Path], name: str) -> None:
    img = matplotlib.image.imread(report[name])
    assert img.ndim == 3 and img.shape[0] >= 500 and img.shape[1] >= 800, img.shape
    gray = img[..., :3].mean(axis=2)
    assert (gray < 0.9).mean() > 0.02  # more than a blank canvas with a few labels
    assert (np.ptp(img[..., :3], axis=2) > 0.3).mean() > 0.002  # coloured data, not only text


def test_orderings_on_the_synthetic_cells(experiment: tuple[list, list, dict]) -> None:
    checks = {c.name: c for c in check_orderings(aggregate(experiment[1]))}
    assert len(checks) == 14
    for name in ("predefined fastest", "voice slowest", "predefined path shortest",
                 "voice path longest", "compliance highest mean force (of compliance, "
                 "wrist, hybrid)", "wrist lowest mean force (of compliance, wrist, hybrid)"):
        assert checks[f"no_obstacle: {name}"].holds, checks[f"no_obstacle: {name}"]
    assert checks["no_obstacle: compliance faster than wrist"].holds
    # wrist/obstacle has no time: slower than all, so voice is not the slowest.
    assert not checks["obstacle: voice slowest"].holds
    assert checks["obstacle: predefined fastest"].holds
    assert checks["obstacle: predefined fastest"].detail.endswith("< wrist n/a (unsettled) s")


def _cell(method: str, time_s: float, path_m: float, force: float) -> CellSummary:
    return CellSummary(
        method=method, scene="obstacle", n=3, n_success=3, success=True, time_s=time_s,
        time_std_s=0.0, path_m=path_m, path_std_m=0.0, force_mean_n=force,
        force_mean_std_n=0.0, force_peak_n=force, force_peak_std_n=0.0,
        time_to_within_s={}, n_commands=0.0, obstacle_contacts=0.0, peak_ply_strain=0.0,
        placement_error_m=0.0,
    )  # fmt: skip


def test_orderings_report_violations_with_numbers() -> None:
    cells = [_cell("compliance", 40.0, 1.0, 3.0), _cell("voice", 30.0, 1.3, 1.0),
             _cell("wrist", 35.0, 1.1, 2.0), _cell("predefined", 12.0, 0.9, 0.5),
             _cell("hybrid", 38.0, 1.0, 4.0)]  # fmt: skip
    checks = {c.name: c for c in check_orderings(cells)}
    assert checks["obstacle: predefined fastest"].holds
    slowest = checks["obstacle: voice slowest"]
    assert not slowest.holds
    assert slowest.detail == (
        "predefined 12 < voice 30 < wrist 35 < hybrid 38 < compliance 40 s"
    )
    assert not checks["obstacle: compliance faster than wrist"].holds
    of3 = "mean force (of compliance, wrist, hybrid)"
    assert not checks[f"obstacle: compliance highest {of3}"].holds
    assert checks[f"obstacle: wrist lowest {of3}"].detail == (
        "wrist 2 < compliance 3 < hybrid 4 N"
    )


def test_paper_table_shipped_with_the_package(tmp_path: Path) -> None:
    table = load_paper_table()
    assert len(table) == 10
    assert table[("compliance", "no_obstacle")] == (25.3, 1.02)
    assert table[("voice", "obstacle")] == (60.7, 1.37)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"columns": ["time"], "methods": {}}))
    with pytest.raises(ReportError, match="columns"):
        load_paper_table(bad)


def test_inputs_are_checked(experiment: tuple[list, list, dict], tmp_path: Path) -> None:
    records, metrics, run_info = experiment
    mismatch = r"records\[0\] is compliance/no_obstacle/seed 0 but metrics\[0\] is .*seed 1"
    with pytest.raises(ReportError, match=mismatch):
        write_report(tmp_path, records[:2], metrics[1:3], run_info=run_info)
    with pytest.raises(ReportError, match=r"run_info\['obstacle'\]"):
        write_report(tmp_path, records[:1], metrics[:1], run_info={"obstacle": {"center": 1}})
