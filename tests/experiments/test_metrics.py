"""Trial metrics and records against synthetic trials with known answers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from comanip.experiments.metrics import (
    DISTANCES_M,
    SETTLE_HOLD_S,
    SPEED_WINDOW_S,
    TrialMetrics,
    aggregate,
    compute_trial_metrics,
    first_motion_time,
    force_stats,
    path_length,
    settle_time,
    settled_by_end,
    tcp_speed,
    time_to_within,
)
from comanip.experiments.record import RecordError, TrialRecord

START = np.array([0.0, 0.0, 0.3])
GOAL = np.array([1.0, 0.0, 0.3])
T = np.round(np.arange(0.0, 14.0 + 1e-9, 0.01), 10)  # 100 Hz, 14 s


def line(stop_m: float = 1.0, noise_m: float = 0.0, seed: int = 0) -> np.ndarray:
    """Still for 1 s, then 0.1 m/s along x from START until `stop_m`, then still."""
    x = np.clip((T - 1.0) * 0.1, 0.0, stop_m)
    tcp = START + np.outer(x, [1.0, 0.0, 0.0])
    return tcp + np.random.default_rng(seed).normal(0.0, noise_m, tcp.shape)


def record(tcp: np.ndarray | None = None, **kw: object) -> TrialRecord:
    """A record of `tcp` with 2 N while moving (t in [1, 11] s), 0 N otherwise."""
    args: dict = dict(
        method="compliance",
        scene="no_obstacle",
        seed=0,
        goal=GOAL,
        t=T,
        tcp=line() if tcp is None else tcp,
        force_norm=np.where((T >= 1.0) & (T <= 11.0), 2.0, 0.0),
        t_motion_start=1.0,
    )
    args.update(kw)
    return TrialRecord(**args)


def test_straight_line_noise_free() -> None:
    tcp = line()
    # The move starts at 1.0 s; the centred 0.2 s speed window sees it up to 0.1 s early.
    assert first_motion_time(T, tcp) == pytest.approx(0.95, abs=0.05)
    # Arrives at 11.0 s; the 0.2 s speed window delays "stopped" by < 0.1 s.
    assert settle_time(T, tcp, GOAL) == pytest.approx(11.0, abs=0.1)
    assert path_length(tcp, T, 1.0, 11.0) == pytest.approx(1.0, abs=1e-12)
    assert path_length(tcp, T, 3.0, 5.0) == pytest.approx(0.2, abs=1e-12)
    got = time_to_within(T, tcp, GOAL, t0=1.0)
    want = {0.5: 5.0, 0.4: 6.0, 0.3: 7.0, 0.2: 8.0, 0.1: 9.0, 0.05: 9.5}
    assert got == pytest.approx(want, abs=0.011)
    m = compute_trial_metrics(record(tcp))
    assert m.success and m.failure_reason is None
    assert m.time_s == pytest.approx(10.0, abs=0.1)
    assert m.path_m == pytest.approx(1.0, abs=1e-9)
    assert m.placement_error_m == pytest.approx(0.0, abs=1e-12)
    # Timing window [1, ~11.08]: 2 N until 11 s then 0 N.
    assert m.force_mean_n == pytest.approx(2.0 * 10.0 / m.time_s, abs=0.01)
    assert m.force_peak_n == 2.0


def test_straight_line_with_noise() -> None:
    tcp = line(noise_m=0.0002, seed=1)  # 0.2 mm per axis, more than an FR3's jitter
    m = compute_trial_metrics(record(tcp))
    assert m.success
    assert m.time_s == pytest.approx(10.0, abs=0.2)
    assert m.path_m == pytest.approx(1.0, rel=0.01)  # the deadband keeps noise out
    for d, want in zip(DISTANCES_M, (5.0, 6.0, 7.0, 8.0, 9.0, 9.5), strict=True):
        assert m.time_to_within_s[d] == pytest.approx(want, abs=0.05)
    # The plain polyline counts the noise as path.
    assert path_length(tcp, T, 1.0, 11.0) > 1.05


def test_motion_start_from_tcp_when_runner_gives_none() -> None:
    m = compute_trial_metrics(record(line(), t_motion_start=None))
    assert m.t_start_s == pytest.approx(0.95, abs=0.05)
    assert m.time_s == pytest.approx(10.1, abs=0.1)  # start and settle seen through the window


def test_never_settles() -> None:
    m = compute_trial_metrics(record(line(stop_m=0.9)))
    assert not m.success
    assert m.failure_reason == (
        "did not settle within 2 cm of the goal by t=14.0 s (closest 0.100 m)"
    )
    assert m.time_s is None and m.t_settle_s is None
    assert m.placement_error_m == pytest.approx(0.1, abs=1e-9)
    assert m.path_m == pytest.approx(0.9, abs=1e-9)
    assert m.time_to_within_s[0.1] == pytest.approx(9.0, abs=0.011)
    assert m.time_to_within_s[0.05] is None


def test_moving_inside_radius_is_not_settled() -> None:
    # Circles 1 cm around the goal at 0.05 m/s until 12 s, then stops on the goal.
    tcp = line()
    circling = (T >= 11.0) & (T < 12.0)
    phase = 5.0 * (T[circling] - 11.0)
    tcp[circling] = GOAL + 0.01 * np.stack([np.sin(phase), 1 - np.cos(phase), 0 * phase], 1)
    assert tcp_speed(T, tcp)[(T > 11.2) & (T < 11.8)].min() > 0.04
    assert settle_time(T, tcp, GOAL) == pytest.approx(12.0, abs=0.1)


def test_hold_must_last() -> None:
    # At the goal for 0.45 s (< 0.5 s hold), away, then back for good at 12 s. Jumps
    # read as fast for half the 0.2 s speed window on either side.
    tcp = np.tile(GOAL, (T.size, 1))
    tcp[T < 11.0] = START
    tcp[(T >= 11.45) & (T < 12.0)] = GOAL + [0.1, 0.0, 0.0]
    assert settle_time(T, tcp, GOAL) == pytest.approx(12.1, abs=0.011)
    assert settle_time(T, tcp, GOAL, hold_s=0.2) == pytest.approx(11.1, abs=0.011)
    tcp[T >= 12.0] = START  # never back
    assert settle_time(T, tcp, GOAL) is None


def test_force_stats_is_time_weighted() -> None:
    t = np.array([0.0, 1.0, 10.0])
    f = np.array([0.0, 10.0, 10.0])
    s = force_stats(t, f, 0.0, 10.0)
    assert s.mean_n == pytest.approx((0.5 * 10.0 * 1.0 + 10.0 * 9.0) / 10.0)  # not 6.67
    assert s.peak_n == 10.0
    assert force_stats(t, f, 0.0, 0.5) == pytest.approx((2.5, 5.0))  # ends interpolated


def test_commands_counted_by_prefix() -> None:
    events = [(1.0, "say: move forward"), (2.0, "mode: voice"), (3.0, "say: stop"),
              (3.1, "tts: stopping"), (4.0, "saying: no")]  # fmt: skip
    assert compute_trial_metrics(record(line(), events=events)).n_commands == 2


def test_steps_timed_out_and_residuals() -> None:
    steps = [("timeout", 0.0045123), ("finished", 0.0019994), ("timeout", 0.0031)]
    m = compute_trial_metrics(record(line(), steps=steps))
    assert m.steps_timed_out == 2
    assert m.step_residuals_mm == [4.512, 1.999, 3.1]
    plain = compute_trial_metrics(record(line()))
    assert (plain.steps_timed_out, plain.step_residuals_mm) == (0, [])


def test_runner_failure_wins() -> None:
    m = compute_trial_metrics(record(line(), failure_reason="ply tore", obstacle_contacts=2))
    assert not m.success and m.failure_reason == "ply tore"
    assert m.time_s == pytest.approx(10.0, abs=0.1)  # still measured
    assert m.obstacle_contacts == 2


def test_record_json_round_trip_is_exact() -> None:
    rng = np.random.default_rng(3)
    r = record(
        line() + rng.normal(0, 1e-3, (T.size, 3)),
        force_norm=rng.random(T.size) * 7.3,
        events=[(1.234567891234, "say: move up"), (2.0, "mode: wrist")],
        peak_ply_strain=0.0123456789,
        failure_reason="timeout",
        extra={"min_clearance_m": 0.0312345},
        goal=rng.random(3),
        steps=[("timeout", 0.0045123), ("finished", 0.00061)],
    )
    back = TrialRecord.from_json(json.dumps(r.to_json()))
    for name in ("goal", "t", "tcp", "force_norm"):
        assert np.array_equal(getattr(back, name), getattr(r, name)), name
    assert back.to_json() == r.to_json()
    assert back.events == r.events and isinstance(back.events[0], tuple)
    assert back.steps == r.steps and isinstance(back.steps[0], tuple)


@pytest.mark.parametrize(
    ("change", "field", "text"),
    [
        ({"tcp": np.zeros((T.size, 2))}, "tcp", "shape"),
        ({"tcp": np.zeros((T.size - 1, 3))}, "tcp", "shape"),
        ({"force_norm": np.full(T.size, np.nan)}, "force_norm", "finite"),
        ({"force_norm": np.full(T.size, -1.0)}, "force_norm", ">= 0"),
        ({"t": T[::-1]}, "t", "increasing"),
        ({"goal": [1.0, 0.0]}, "goal", "shape"),
        ({"t_motion_start": float("inf")}, "t_motion_start", "finite"),
        ({"events": [(1.0, 3)]}, "events[0]", "(time, text)"),
        ({"obstacle_contacts": -1}, "obstacle_contacts", ">= 0"),
        ({"method": ""}, "method", "non-empty"),
        ({"extra": {"x": float("nan")}}, "extra['x']", "finite"),
        ({"steps": [(0.001, "finished")]}, "steps[0]", "(status, residual_m)"),
        ({"steps": [("timeout", -0.001)]}, "steps[0]", ">= 0"),
    ],
)
def test_record_validation_names_the_field(change: dict, field: str, text: str) -> None:
    with pytest.raises(RecordError, match=r"`" + field.replace("[", r"\[") + r"`.*" + text):
        record(**change)


def test_record_from_json_rejects_unknown_and_missing_keys() -> None:
    data = record(line()).to_json()
    with pytest.raises(RecordError, match="unknown keys \\['colour'\\]"):
        TrialRecord.from_json({**data, "colour": 1})
    del data["tcp"]
    with pytest.raises(RecordError, match="lacks \\['tcp'\\]"):
        TrialRecord.from_json(data)


def _metrics(
    method: str, scene: str, seed: int, time_s: float | None, **kw: object
) -> TrialMetrics:
    base: dict = dict(
        method=method, scene=scene, seed=seed, success=time_s is not None, failure_reason=None,
        t_start_s=1.0, t_settle_s=None if time_s is None else 1.0 + time_s, time_s=time_s,
        path_m=1.0, force_mean_n=2.0, force_peak_n=5.0,
        time_to_within_s={0.5: 5.0, 0.05: 9.0}, n_commands=0, obstacle_contacts=0,
        peak_ply_strain=0.01, placement_error_m=0.005,
    )  # fmt: skip
    base.update(kw)
    return TrialMetrics(**base)


def test_aggregate_means_stds_and_missing() -> None:
    ms = [
        _metrics("voice", "obstacle", 0, 10.0, path_m=1.2, n_commands=11),
        _metrics("voice", "obstacle", 1, 11.0, path_m=1.4, n_commands=12),
        _metrics("voice", "obstacle", 2, 12.0, path_m=1.3, n_commands=13,
                 time_to_within_s={0.5: 6.0, 0.05: None}),
        _metrics("compliance", "obstacle", 0, None, force_mean_n=8.0),
        _metrics("compliance", "no_obstacle", 0, 20.0),
    ]  # fmt: skip
    cells = aggregate(ms)
    assert [(c.method, c.scene) for c in cells] == [
        ("compliance", "no_obstacle"), ("compliance", "obstacle"), ("voice", "obstacle")
    ]  # fmt: skip
    voice = cells[2]
    assert (voice.n, voice.n_success, voice.success) == (3, 3, True)
    assert voice.time_s == pytest.approx(11.0) and voice.time_std_s == pytest.approx(1.0)
    assert voice.path_m == pytest.approx(1.3) and voice.path_std_m == pytest.approx(0.1)
    assert voice.n_commands == pytest.approx(12.0)
    assert voice.time_to_within_s == {0.5: pytest.approx(5.0 + 1 / 3), 0.05: None}
    unsettled = cells[1]
    assert (unsettled.n_success, unsettled.success, unsettled.time_s) == (0, False, None)
    assert unsettled.force_mean_n == 8.0
    assert cells[0].time_std_s == 0.0  # one trial
    json.dumps(voice.to_json(), allow_nan=False)
    assert set(voice.to_json()["std"]) == {"time_s", "path_m", "force_mean_n", "force_peak_n"}


def test_trial_metrics_json_round_trip() -> None:
    m = compute_trial_metrics(record(line(stop_m=0.9), steps=[("timeout", 0.004)]))
    d = json.loads(json.dumps(m.to_json(), allow_nan=False))
    assert (d["steps_timed_out"], d["step_residuals_mm"]) == (1, [4.0])
    assert d["time_to_within_s"]["0.05"] is None and "0.5" in d["time_to_within_s"]
    assert TrialMetrics.from_json(d) == m


def test_a_slow_creep_before_the_move_is_not_its_start() -> None:
    """A compliant arm creeps under the ply's pull (15 mm in 3 s, 5 mm/s) before the
    person moves it at 0.1 m/s from 4 s on: the trial starts with the move."""
    creep = np.clip(T, 0.0, 3.0) * 0.005
    move = np.clip((T - 4.0) * 0.1, 0.0, 0.5)
    tcp = START + np.outer(creep + move, [1.0, 0.0, 0.0])
    assert first_motion_time(T, tcp) == pytest.approx(3.95, abs=0.05)
    assert first_motion_time(T, START + np.outer(creep, [1.0, 0.0, 0.0])) is None  # 15 mm


def test_the_live_settle_check_agrees_with_the_metrics() -> None:
    # The trial checks every 0.1 s whether the TCP has settled, on the last 3 s. There the
    # first speeds are taken over a shortened window: a TCP jittering at 1.5 cm/s that
    # holds still for 0.43 s looks settled from where the tail begins, but not in the whole
    # record, which the metrics test (a wrist trial ended "settled" and then failed so).
    t = np.arange(0.0, 6.0, 0.01)
    x, pos, sign = np.zeros_like(t), 0.0, 1.0
    for i in range(1, t.size):
        if not 3.02 <= t[i] < 3.45:
            pos += sign * 0.015 * 0.01
            sign = -sign if abs(pos) > 0.006 else sign
        x[i] = pos
    tcp = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
    goal, tail = np.zeros(3), 300
    tail_alone = []
    for end in range(tail, t.size, 10):
        start = settle_time(t[end - tail:end], tcp[end - tail:end], goal)
        if start is not None and t[end - 1] >= start + SETTLE_HOLD_S + SPEED_WINDOW_S:
            tail_alone.append(end)
        assert not settled_by_end(list(t[:end]), list(tcp[:end]), goal, tail)
    assert tail_alone  # the case the check must not fall for arises here
    assert settle_time(t, tcp, goal) is None
    still = tcp.copy()
    still[400:] = still[400]  # holds from 4.0 s: settled once the window is complete
    assert not settled_by_end(list(t[:460]), list(still[:460]), goal, tail)
    assert settled_by_end(list(t[:480]), list(still[:480]), goal, tail)
