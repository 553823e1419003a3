"""Parameter validation, fault handling and filter behaviour of the impedance controller."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comanip.control import impedance_law as law
from comanip.control.impedance import CartesianImpedanceController

RNG = np.random.default_rng(7)
JAC = RNG.normal(size=(6, 7))
Q = RNG.normal(size=7) * 0.3


def make(**kwargs: object) -> CartesianImpedanceController:
    c = CartesianImpedanceController(**kwargs)  # type: ignore[arg-type]
    c.init_reference_pose([0.3, 0.0, 0.5], [1.0, 0.0, 0.0, 0.0])
    c.init_nullspace_config(Q)
    return c


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"stiffness": [-1, 0, 0, 0, 0, 0]}, "stiffness"),
        ({"stiffness": [1, 2, 3]}, "stiffness"),
        ({"nullspace_stiffness": -2.0}, "nullspace_stiffness"),
        ({"damping_factors": [1, 1, 1, 1, 1, 1, -0.1]}, "damping_factors"),
        ({"damping_factors": [1, 1]}, "damping_factors"),
        ({"filter": {"pose": 0.0}}, "filter"),
        ({"filter": {"pose": 1.5}}, "filter"),
        ({"filter": {"posture": 0.5}}, "filter"),
        ({"update_frequency": 0.0}, "update_frequency"),
        ({"max_torque_delta": -1.0}, "max_torque_delta"),
    ],
)
def test_bad_parameters_name_the_parameter(kwargs: dict[str, object], name: str) -> None:
    with pytest.raises(ValueError, match=f"`{name}"):
        CartesianImpedanceController(**kwargs)  # type: ignore[arg-type]


def test_bad_shapes_in_compute_are_refused() -> None:
    c = make()
    with pytest.raises(ValueError, match="jacobian"):
        c.compute(Q, np.zeros(7), [0.3, 0, 0.5], [1, 0, 0, 0], np.zeros((7, 6)))
    with pytest.raises(ValueError, match="unit quaternion"):
        c.set_reference_pose([0, 0, 0], [1, 1, 0, 0])


@pytest.mark.parametrize("field", ["q", "dq", "position", "orientation", "jacobian"])
def test_non_finite_state_holds_last_command(field: str) -> None:
    c = make(max_torque_delta=1e9)
    args = [
        Q.copy(),
        np.zeros(7),
        np.array([0.32, 0.01, 0.5]),
        np.array([1.0, 0, 0, 0]),
        JAC.copy(),
    ]
    good = c.compute(*args)
    assert c.fault is None
    index = ["q", "dq", "position", "orientation", "jacobian"].index(field)
    bad = [a.copy() for a in args]
    bad[index].flat[0] = math.nan
    tau = c.compute(*bad)
    assert np.all(np.isfinite(tau))
    np.testing.assert_array_equal(tau, good)
    assert c.fault is not None and "non-finite" in c.fault
    assert c.fault_count == 1
    c.compute(*args)
    assert c.fault is None


def test_huge_state_never_yields_inf() -> None:
    c = make(max_torque_delta=1e9)
    tau = c.compute(Q, np.full(7, 1e308), [0.3, 0, 0.5], [1, 0, 0, 0], JAC * 1e300)
    assert np.all(np.isfinite(tau))


def test_torque_rate_limit_caps_each_tick() -> None:
    c = make(stiffness=[1500] * 3 + [100] * 3, max_torque_delta=0.5)
    c.set_reference_pose([0.5, 0.2, 0.3], [1, 0, 0, 0])
    previous = np.zeros(7)
    for _ in range(20):
        tau = c.compute(Q, np.zeros(7), [0.3, 0, 0.5], [1, 0, 0, 0], JAC)
        assert np.max(np.abs(tau - previous)) <= 0.5 + 1e-12
        previous = tau
    assert np.max(np.abs(tau)) > 5.0  # it does get there, 0.5 Nm per tick


def test_filter_step_matches_reference_formula() -> None:
    f, p = 1000.0, 0.3
    kappa = -1.0 / math.log(1.0 - p)
    assert law.filter_step(f, p) == pytest.approx(1.0 / (kappa * f + 1.0), rel=1e-15)
    assert law.filter_step(f, 1.0) == 1.0


def test_stiffness_filter_converges_and_damping_follows() -> None:
    c = make(filter={"stiffness": 0.5})
    c.set_stiffness([1000, 0, 0, 10, 10, 10], nullspace_stiffness=4.0)
    for _ in range(200):
        c.compute(Q, np.zeros(7), [0.3, 0, 0.5], [1, 0, 0, 0], JAC)
    k = c.stiffness
    assert 300.0 < k[0] < 1000.0  # moving, not jumped
    for _ in range(20000):
        c.compute(Q, np.zeros(7), [0.3, 0, 0.5], [1, 0, 0, 0], JAC)
    np.testing.assert_allclose(c.stiffness, [1000, 0, 0, 10, 10, 10], atol=1e-3)
    np.testing.assert_allclose(c.damping[:3], [2 * math.sqrt(1000), 0, 0], atol=0.05)
    assert c.nullspace_stiffness == pytest.approx(4.0, abs=1e-4)


def test_pose_error_sign_convention() -> None:
    c = make(stiffness=[0] * 6, nullspace_stiffness=0.0)
    c.compute(Q, np.zeros(7), [0.35, -0.02, 0.5], [-1.0, 0, 0, 0], JAC)  # q = -q_d
    np.testing.assert_allclose(c.pose_error, [0.05, -0.02, 0, 0, 0, 0], atol=1e-15)


def test_track_reference_sets_what_the_one_by_one_setters_would() -> None:
    # The velocity feed-forward D v and the posture led by (d_ns / k_ns) dq.
    tracked, manual = make(), make()
    p, quat = np.array([0.35, -0.02, 0.45]), np.array([1.0, 0.0, 0.0, 0.0])
    v, dq = np.array([0.2, -0.1, 0.05]), RNG.normal(size=7) * 0.1
    tracked.track_reference(p, quat, v, Q, dq)
    lead = manual.nullspace_damping / manual.nullspace_stiffness
    manual.set_reference_pose(p, quat)
    manual.set_nullspace_config(Q + lead * dq)
    manual.apply_wrench(np.concatenate([manual.damping[:3] * v, np.zeros(3)]))
    np.testing.assert_array_equal(tracked._state, manual._state)
    lists = make()  # anything array-like takes the checked path, with the same result
    lists.track_reference(p.tolist(), quat.tolist(), v.tolist(), Q.tolist(), dq.tolist())
    np.testing.assert_array_equal(lists._state, manual._state)


@pytest.mark.parametrize(
    ("index", "value", "name"),
    [(0, [0.3, 0.0], "position"), (0, [0.3, np.nan, 0.5], "position"),
     (1, [1.0, 1.0, 0.0, 0.0], "unit quaternion"), (2, [np.inf, 0.0, 0.0], "velocity"),
     (3, np.zeros(6), "q_posture"), (4, np.full(7, np.nan), "dq_posture")],
)
def test_track_reference_refuses_bad_input_and_writes_nothing(index: int, value: object,
                                                              name: str) -> None:
    c = make()
    before = c._state.copy()
    args: list[object] = [np.array([0.3, 0.0, 0.5]), np.array([1.0, 0.0, 0.0, 0.0]),
                          np.zeros(3), Q.copy(), np.zeros(7)]
    args[index] = np.asarray(value, dtype=np.float64)
    with pytest.raises(ValueError, match=name):
        c.track_reference(*args)  # type: ignore[arg-type]
    np.testing.assert_array_equal(c._state, before)
