"""User control laws: Python laws closed like the built-ins, and the
measurement every controller reads."""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from clusters import local_cluster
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
    assert fq.Measurement._fields == ("t", "theta_d", *names, "ts", "alpha")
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


# ----------------------------------------------------------- expression laws

#: The built-in laws restated as expressions, with the paper presets' gains.
THETA_N = "theta - theta_d"


def _pid_expression(p: fq.PIDController) -> fq.ExpressionController:
    return fq.ExpressionController(
        command="-kp*theta_n - kd*theta_dot - ki*integral",
        params={"kp": p.kp, "ki": p.ki, "kd": p.kd},
        defs={"theta_n": THETA_N},
        states={"integral": ("theta_n", 0.0)},
    )


def _adaptive_expression(p: fq.AdaptiveController) -> fq.ExpressionController:
    return fq.ExpressionController(
        command="-k*u_a - (k1 + T_hat)*tip - I_hat*beta*theta_dot - k_theta*theta_n",
        params={n: getattr(p, n) for n in ("k", "k1", "beta", "k_theta", "a1", "a2", "a3", "a4")},
        defs={"theta_n": THETA_N, "u_a": "theta_dot + beta*theta_n"},
        states={
            "T_hat": ("a1*tip*u_a - a1*a2*T_hat", p.t_hat0),
            "I_hat": ("a3*beta*theta_dot*u_a - a3*a4*I_hat", p.i_hat0),
        },
    )


def _proposed_expression(p: fq.ProposedController) -> fq.ExpressionController:
    mu = {f"mu{i + 1}": m for i, m in enumerate(p.mu)}
    gains = {n: getattr(p, n) for n in ("k", "k_theta", "beta", "k1", "o2", "w")}
    return fq.ExpressionController(
        command="-e1_hat^2 * n^2 * u_a / (abs(e1_hat*n*u_a) + w)",  # eq. (17)
        params={**gains, **mu},
        defs={
            "theta_n": THETA_N,
            "u_a": "theta_dot + beta*theta_n",
            "n": "k*u_a + I_hat*beta*theta_dot + (T_hat + k1)*tip + k_theta*theta_n"
            " + tanh(u_a/o2)*r_hat",  # eq. (16)
        },
        states={
            "e1_hat": ("mu1*u_a*n - mu1*mu2*e1_hat", p.e1_hat0),  # eqs. (18)-(21)
            "I_hat": ("mu3*u_a*beta*theta_dot - mu3*mu4*I_hat", p.i_hat0),
            "r_hat": ("mu5*u_a*tanh(u_a/o2) - mu5*mu6*r_hat", p.r_hat0),
            "T_hat": ("mu7*u_a*tip - mu7*mu8*T_hat", p.t_hat0),
        },
    )


RESTATED = {
    "pid": _pid_expression,
    "adaptive": _adaptive_expression,
    "proposed": _proposed_expression,
}


def _restated(controller: fq.Controller, by: str) -> fq.ExpressionController:
    """The law restated by this file's own text, or by the core's
    (``Controller.restated``)."""
    law = RESTATED[controller.kind](controller) if by == "test" else controller.restated()
    assert isinstance(law, fq.ExpressionController)
    return law


def test_only_the_papers_laws_have_a_restatement():
    assert fq.NoControl().restated() is None
    assert fq.OpenLoop(torque=1.0).restated() is None
    assert fq.PythonController(lambda m: 0.0).restated() is None
    law = fq.PIDController(kp=3.0).restated()
    assert law is not None and law.params["kp"] == 3.0


@pytest.mark.parametrize("by", ["test", "core"])
@pytest.mark.parametrize("method", METHODS)
def test_the_built_in_laws_restated_as_expressions_equal_them(method, by):
    sc = fq.scenarios.paper(method)
    ref = fq.simulate(sc)
    res = fq.simulate(sc, controller=_restated(sc.controller, by))
    assert _theta_gap(res, ref) <= 1e-9
    assert res.n_switches == ref.n_switches
    # u_a = theta_dot + beta theta_n reads the hub rate, which a step's
    # torque moves at once by up to dt / I per N m: the two solves' jump
    # tolerances (1e-9 of the torque, each) allow 2e-9 max|tau| dt / I
    # between them (2.1e-8 on the proposed preset; measured 4.4e-9).
    u_a_bound = 2e-9 * np.max(np.abs(ref.tau)) * sc.dt / sc.plant.I
    # The same outputs, by name: the law's states (the restatement lists
    # them in its own order) and u_a where it has one.
    assert sorted(res.outputs) == sorted(ref.outputs)
    for name in ref.outputs:
        atol = u_a_bound if name == "u_a" else 1e-9
        np.testing.assert_allclose(
            res.outputs[name], ref.outputs[name], rtol=0, atol=atol, err_msg=name
        )


def test_an_expression_law_round_trips_through_toml_and_the_cli(tmp_path):
    from flexquant.cli import main as cli_main

    sc = fq.scenarios.paper("adaptive")
    sc = sc.replace(controller=_adaptive_expression(sc.controller), t_end=1.0)
    path = tmp_path / "law.toml"
    sc.save(path)
    assert 'kind = "expression"' in path.read_text()
    back = fq.Scenario.load(path)
    assert back == sc
    ref = fq.simulate(sc)
    np.testing.assert_array_equal(fq.simulate(back).theta, ref.theta)
    out = tmp_path / "run.npz"
    assert cli_main(["simulate", str(path), "--out", str(out)]) == 0
    with np.load(out) as z:
        np.testing.assert_array_equal(z["theta"], ref.theta)


@pytest.mark.parametrize(
    ("kwargs", "name", "text"),
    [
        ({"command": "kp*thta", "params": {"kp": 1.0}}, "controller.command", "column 4: unknown"),
        (
            {"command": "theta / g", "params": {"g": 0.0}},
            "controller.command",
            "column 7: division",
        ),
        ({"command": "2 *"}, "controller.command", "column 4: expected"),
        ({"defs": {"a": "sqrt(theta"}}, "controller.defs.a", "column 11: expected `)`"),
        ({"states": {"x": ("x + nope", 0.0)}}, "controller.states.x.rate", "column 5: unknown"),
        ({"states": {"x": 1.0}}, "controller.states.x", "a pair [rate, initial]"),
        ({"params": {"k": math.inf}}, "controller.params.k", "finite"),
        ({"command": 1.0}, "controller.command", "string"),
    ],
)
def test_bad_expressions_are_refused_when_built_naming_the_place(kwargs, name, text):
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.ExpressionController(**kwargs)
    assert ei.value.name == name
    assert text in str(ei.value)


def test_a_sweep_of_an_expression_law_is_the_sweep_of_the_built_in():
    sc = fq.scenarios.paper("pid").replace(t_end=2.0)
    space = {"plant.EI": ("uniform", 0.12, 0.2), "dead_zone.l1": [0.1, 0.25]}
    ref = fq.sweep(sc, space, n=3, seed=4, progress=False)
    # The gains are params: "controller.params.kp" is a path like any other.
    expr = sc.replace(controller=_pid_expression(sc.controller))
    got = fq.sweep(expr, space, n=3, seed=4, progress=False)
    assert list(got.status) == list(ref.status)
    np.testing.assert_allclose(got.settling_time_s, ref.settling_time_s, rtol=0, atol=1e-9)
    kp = fq.sweep(expr, {"controller.params.kp": [10.0, 40.0]}, progress=False)
    assert kp.settling_time_s.iloc[0] != kp.settling_time_s.iloc[1]


# ------------------------------------------------------ sweeps of Python laws

PY_SPACE = {
    "plant.EI": [0.157, -1.0],
    "initial.theta": [0.0, 1e300],
    "dead_zone.l1": ("uniform", 0.1, 0.3),
}


def _py_pd() -> fq.PythonController:
    return fq.PythonController(lambda m: -20.0 * (m.theta - m.theta_d) - 5.0 * m.theta_dot)


def test_a_python_law_sweeps_in_worker_processes_as_in_a_serial_loop():
    sc = fq.scenarios.paper("pid").replace(t_end=1.0, controller=_py_pd())
    serial = fq.sweep(sc, PY_SPACE, n=2, seed=2, progress=False, keep_trajectory=True)
    # The loop the sweep stands for, one simulate per sample.
    for _, row in serial.iterrows():
        s = sc
        for path in PY_SPACE:
            s = s.set(path, row[path])
        if row["status"] == "ok":
            np.testing.assert_array_equal(row["theta"], fq.simulate(s).theta)
    assert set(serial.status) == {"ok", "invalid", "diverged"}
    par = fq.sweep(
        sc, PY_SPACE, n=2, seed=2, progress=False, keep_trajectory=True, processes=2, chunk_size=2
    )
    assert list(par.status) == list(serial.status)
    assert list(par.reason) == list(serial.reason)
    for col in ("dead_zone.l1", "settling_time_s", "tip_steady_m", "t_diverged"):
        np.testing.assert_array_equal(par[col], serial[col])
    for a, b in zip(par.theta, serial.theta, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_python_law_that_cannot_be_shipped_is_refused_naming_the_law():
    import threading

    lock = threading.Lock()

    def law(m: fq.Measurement) -> float:
        with lock:
            return 0.0

    sc = fq.scenarios.paper("pid").replace(t_end=0.1, controller=fq.PythonController(law))
    with pytest.raises(fq.InvalidParameterError, match="cannot be shipped") as ei:
        fq.sweep(sc, {"plant.EI": [0.157]}, processes=2, progress=False)
    assert ei.value.name == "controller.law"
    # In this process it runs.
    assert list(fq.sweep(sc, {"plant.EI": [0.157]}, progress=False).status) == ["ok"]
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(fq.scenarios.paper("pid"), {"plant.EI": [0.157]}, processes=2, progress=False)
    assert ei.value.name == "processes"


def test_a_failing_python_law_is_a_failed_sample():
    def law(m: fq.Measurement) -> float:
        if m.t > 0.05:
            raise RuntimeError("law broke")
        return 0.0

    sc = fq.scenarios.paper("pid").replace(t_end=0.1, controller=fq.PythonController(law))
    df = fq.sweep(sc, {"plant.EI": [0.157]}, progress=False)
    assert list(df.status) == ["failed"]
    assert "RuntimeError: law broke" in df.reason.iloc[0]


@pytest.mark.slow
def test_expression_and_python_laws_sweep_on_dask_as_locally():
    pytest.importorskip("dask.distributed")
    with local_cluster(2) as client:
        base = fq.scenarios.paper("adaptive").replace(t_end=1.0)
        expr = base.replace(controller=_adaptive_expression(base.controller))
        space = {"plant.EI": ("uniform", 0.12, 0.2), "controller.params.k": [1.8, 3.0]}
        local = fq.sweep(expr, space, n=2, seed=3, progress=False)
        remote = fq.sweep(expr, space, n=2, seed=3, chunk_size=2, client=client, progress=False)
        for col in local.columns:
            np.testing.assert_array_equal(local[col], remote[col], err_msg=col)
        py = base.replace(controller=_py_pd())
        space = {"plant.EI": ("uniform", 0.12, 0.2)}
        serial = fq.sweep(py, space, n=3, seed=3, progress=False)
        remote = fq.sweep(py, space, n=3, seed=3, chunk_size=2, client=client, progress=False)
        for col in serial.columns:
            np.testing.assert_array_equal(serial[col], remote[col], err_msg=col)


# ------------------------------------------------------ the deflection profile


@pytest.mark.parametrize("ts", [None, 2e-3], ids=["implicit", "sampled"])
def test_a_law_reading_the_profile_sees_the_state_it_is_evaluated_at(ts):
    # The profile's tip is the measured tip at every trial state: a law that
    # reads alpha[-1] runs exactly as the same law reading m.tip, closed
    # implicitly (the profile shifted with the trial torque) or sampled.
    sc = fq.scenarios.paper("pid").replace(t_end=2.0, ts=ts)
    seen: list[int] = []

    def by_profile(m: fq.Measurement) -> float:
        seen.append(len(m.alpha))
        return -20.0 * (m.theta - m.theta_d) - 5.0 * m.theta_dot - 3.0 * m.alpha[-1]

    def by_tip(m: fq.Measurement) -> float:
        assert m.alpha is None
        return -20.0 * (m.theta - m.theta_d) - 5.0 * m.theta_dot - 3.0 * m.tip

    a = fq.simulate(sc, controller=fq.PythonController(by_profile, profile=True))
    b = fq.simulate(sc, controller=fq.PythonController(by_tip))
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.alpha, b.alpha, rtol=0, atol=1e-12)
    assert set(seen) == {sc.n_nodes + 1}
    # The tip feedback changes the run, so the comparison has bite.
    pd = fq.simulate(sc, controller=_py_pd())
    assert np.max(np.abs(pd.theta - b.theta)) > 1e-6
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.PythonController(by_tip, profile="yes")
    assert ei.value.name == "controller.profile"


@pytest.mark.parametrize("by", ["test", "core"])
@pytest.mark.parametrize("method", METHODS)
def test_restated_laws_equal_the_built_ins_on_the_rig(method, by):
    """On the rig model (command_gain, DAC, motor, sensors at 1 kHz) the
    restated laws read the sensors' signals as the built-ins do."""
    sc = fq.scenarios.rig(method).replace(t_end=3.0)
    ref = fq.simulate(sc)
    res = fq.simulate(sc, controller=_restated(sc.controller, by))
    assert _theta_gap(res, ref) <= 1e-9
    np.testing.assert_array_equal(res.theta_measured, ref.theta_measured)


def test_with_sensors_a_law_reads_the_sensors_and_nan_where_none_reads():
    seen = []

    def law(m):
        seen.append(m)
        return 0.0

    sc = fq.scenarios.rig("none").replace(
        t_end=0.01,
        controller=fq.PythonController(law),
        initial=fq.PolynomialState(alpha=(0, 0, 0.05)),
    )
    res = fq.simulate(sc)
    m = seen[-1]
    count = 2 * np.pi / sc.sensors.encoder_counts
    assert m.theta == round(m.theta / count) * count
    assert m.tip == res.tip_measured[-1] and m.tip != res.tip[-1]
    assert np.isfinite(m.tip_dot) and m.tip_dot != 0.0  # the gauge's filtered rate
    for name in ("tip_slope", "root_curvature", "root_shear", "tau_last"):
        assert math.isnan(getattr(m, name)), name
