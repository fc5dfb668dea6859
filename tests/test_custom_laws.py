"""User control laws: Python laws closed like the built-ins, and the
measurement every controller reads."""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from flexquant import _core

METHODS = ("pid", "adaptive", "proposed")


def _theta_gap(a: fq.SimResult, b: fq.SimResult) -> float:
    assert a.success and b.success
    assert a.t.shape == b.t.shape
    return float(np.max(np.abs(a.theta - b.theta)))


# ------------------------------------------------------------- measurement


def test_python_reads_the_measurement_from_the_core_table():
    names = [d["name"] for d in _core.measured()]
    assert [s.name for s in fq.MEASURED] == names
    assert fq.Measurement._fields == ("t", "theta_d", *names, "ts")
    for want in ("tip_dot", "tip_slope", "root_curvature", "root_shear", "tau_last"):
        assert want in names
    held = [s.name for s in fq.MEASURED if s.held]
    assert held == ["tau_last"]


def test_a_law_sees_the_state_it_is_evaluated_at():
    # Sampled every step (ts = dt), the law reads the state the run records
    # at the same instant: compare the measurement with the recorded
    # signals, and tau_last with the torque recorded one instant before.
    seen: list[tuple[float, ...]] = []

    def law(m: fq.Measurement) -> float:
        seen.append(tuple(m))
        return -20.0 * (m.theta - m.theta_d) - 5.0 * m.theta_dot

    sc = fq.scenarios.paper("pid").replace(
        dt=1e-4, ts=1e-4, t_end=0.05, stride=1, scheme="implicit"
    )
    res = fq.simulate(sc, controller=fq.PythonController(law))
    got = {f: np.array([s[i] for s in seen]) for i, f in enumerate(fq.Measurement._fields)}
    np.testing.assert_allclose(got["t"], res.t[: len(seen)], rtol=0, atol=1e-15)
    for name in ("theta", "theta_dot", "tip"):
        np.testing.assert_array_equal(got[name], getattr(res, name)[: len(seen)])
    np.testing.assert_array_equal(got["ts"], 1e-4)
    # The torque held before instant k is the one recorded at k - 1.
    np.testing.assert_array_equal(got["tau_last"][1:], res.tau[: len(seen) - 1])
    assert got["tau_last"][0] == 0.0
    # The tip rate is the rate of the state: the trapezoidal rule steps
    # q_{n+1} = q_n + dt (v_n + v_{n+1}) / 2, which the recorded tip and the
    # measured tip rate satisfy to rounding.
    tip, rate = res.tip[: len(seen)], got["tip_dot"]
    step = np.diff(tip) / 1e-4
    mean = 0.5 * (rate[1:] + rate[:-1])
    np.testing.assert_allclose(step, mean, rtol=0, atol=1e-9 * float(np.max(np.abs(rate))))
    assert np.ptp(rate) > 0.1


# --------------------------------------------------------- Python laws


def test_a_python_pd_equals_the_built_in_pid_without_integral():
    sc = fq.scenarios.paper("pid")
    ref = fq.simulate(sc, controller=fq.PIDController(kp=20.0, ki=0.0, kd=5.0))
    law = fq.PythonController(lambda m: -20.0 * (m.theta - m.theta_d) - 5.0 * m.theta_dot)
    res = fq.simulate(sc, controller=law)
    assert _theta_gap(res, ref) <= 1e-9
    assert res.metrics()["settling_time_s"] == pytest.approx(ref.metrics()["settling_time_s"])


def _adaptive_law(p: fq.AdaptiveController) -> fq.PythonController:
    def u_a(m: fq.Measurement) -> float:
        return float(m.theta_dot + p.beta * (m.theta - m.theta_d))

    def law(m: fq.Measurement, x: tuple[float, float]) -> float:
        t_hat, i_hat = x
        return (
            -p.k * u_a(m)
            - (p.k1 + t_hat) * m.tip
            - i_hat * p.beta * m.theta_dot
            - p.k_theta * (m.theta - m.theta_d)
        )

    def rates(m: fq.Measurement, x: tuple[float, float]) -> tuple[float, float]:
        t_hat, i_hat = x
        return (
            p.a1 * m.tip * u_a(m) - p.a1 * p.a2 * t_hat,
            p.a3 * p.beta * m.theta_dot * u_a(m) - p.a3 * p.a4 * i_hat,
        )

    return fq.PythonController(law, rates=rates, states={"T_hat": p.t_hat0, "I_hat": p.i_hat0})


@pytest.mark.parametrize("fast", [False, True], ids=["paper-rates", "fast-rates"])
def test_a_python_restatement_of_the_adaptive_baseline_equals_it(fast):
    sc = fq.scenarios.paper("adaptive")
    p = sc.controller
    assert isinstance(p, fq.AdaptiveController)
    if fast:
        # Rates 100 times the paper's, so the estimates move and the test
        # has bite on the states' rule.
        p = p.replace(a1=10.0, a3=10.0, i_hat0=0.05)
    ref = fq.simulate(sc, controller=p)
    res = fq.simulate(sc, controller=_adaptive_law(p))
    assert _theta_gap(res, ref) <= 1e-9
    np.testing.assert_allclose(res.T_hat, ref.T_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.I_hat, ref.I_hat, rtol=0, atol=1e-9)
    assert np.ptp(ref.T_hat) > (1e-6 if not fast else 1e-4)


def test_a_stateful_law_with_the_wrong_rates_length_fails_clearly():
    law = fq.PythonController(lambda m, x: 0.0, rates=lambda m, x: (1.0, 2.0), states={"a": 0.0})
    with pytest.raises(ValueError, match="returned 2 values for 1 states"):
        fq.simulate(fq.scenarios.paper("pid"), t_end=0.01, controller=law)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"rates": lambda m, x: ()}, "controller.rates"),
        ({"states": {"a": 0.0}}, "controller.rates"),
        ({"states": {"a b": 0.0}, "rates": lambda m, x: (0.0,)}, "controller.states"),
        ({"states": {"a": math.nan}, "rates": lambda m, x: (0.0,)}, "controller.states.a"),
        ({"states": {"a": "1"}, "rates": lambda m, x: (0.0,)}, "controller.states.a"),
        ({"states": [1.0], "rates": lambda m, x: (0.0,)}, "controller.states"),
        ({"rates": 3}, "controller.rates"),
    ],
)
def test_bad_python_law_arguments_name_the_parameter(kwargs, name):
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.PythonController(lambda m: 0.0, **kwargs)
    assert ei.value.name == name
