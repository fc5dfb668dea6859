"""LinearController: a state-space law on named measured signals, against
the built-in PID it can express, against the exported model's closed loop,
from python-control designs, in files, sweeps and on Dask, and its named
errors."""

from __future__ import annotations

import itertools

import flexquant as fq
import numpy as np
import pytest
from clusters import local_cluster
from scipy import linalg, signal

REST_PID = fq.scenarios.paper("pid").replace(
    quantizer=None, dead_zone=None, t_end=2.0, scheme="exponential", dt=1e-3
)


def _pid_as_linear(kp: float, ki: float, kd: float) -> fq.LinearController:
    """PID as a linear law: x' = theta - theta_d, u = -ki x - kp (theta -
    theta_d) - kd theta_dot."""
    return fq.LinearController.from_system(
        ([[0.0]], [[1.0, -1.0, 0.0]], [[-ki]], [[-kp, kp, -kd]]),
        inputs=["theta", "theta_d", "theta_dot"],
    )


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> None:
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * np.abs(b).max())


@pytest.mark.parametrize("ts", [None, 1e-3])
def test_a_linear_law_with_an_integrator_is_the_pid(ts):
    pid = fq.PIDController(kp=20.0, ki=5.0, kd=5.0)
    sc = REST_PID.replace(controller=pid, ts=ts)
    lin = sc.replace(controller=_pid_as_linear(20.0, 5.0, 5.0))
    a, b = fq.simulate(sc), fq.simulate(lin)
    # The ZOH step of the integrator with theta_n held is the PID's
    # rectangle rule, exactly; the two laws sum their terms in another
    # order, and the implicit loop's solve stops at 1e-13 relative: 1e-10
    # of the trajectory leaves room for that rounding to grow over the run.
    for name in ("theta", "tip", "tau"):
        _close(getattr(b, name), getattr(a, name), 1e-10)


def test_on_the_papers_chain_too():
    sc = fq.scenarios.paper("pid").replace(t_end=3.0)
    lin = sc.replace(controller=_pid_as_linear(sc.controller.kp, sc.controller.ki,
                                               sc.controller.kd))  # fmt: skip
    a, b = fq.simulate(sc), fq.simulate(lin)
    # Through the quantizer the same rounding may move a switching instant by
    # a step; the metrics of Table I agree to 1e-6.
    ma, mb = a.metrics(), b.metrics()
    for k in ma:
        if isinstance(ma[k], float) and np.isfinite(ma[k]):
            assert mb[k] == pytest.approx(ma[k], rel=1e-6, abs=1e-12), k


def test_the_sampled_loop_is_the_exact_sampled_data_system_of_the_export():
    """A continuous dynamic law (PD on the hub and a low-passed tip) in a
    loop sampled every Ts: plant and law both discretised exactly under
    zero-order hold from the export give the same trajectory."""
    ts = 1e-3
    # x' = 50 (tip - x), u = 10 x - 20 theta - 5 theta_dot; the sampled
    # loop is stable (spectral radius 0.99992, an aliased high mode).
    law_ss = ([[-50.0]], [[0.0, 0.0, 50.0]], [[10.0]], [[-20.0, -5.0, 0.0]])
    law = fq.LinearController.from_system(law_ss, inputs=["theta", "theta_dot", "tip"])
    sc = REST_PID.replace(
        controller=law, ts=ts, dt=ts / 4, theta_d=0.0, stride=4, t_end=1.0,
        disturbance=fq.NoDisturbance(),
    )  # fmt: skip
    res = fq.simulate(sc)

    plant = fq.lti(sc, outputs=["theta", "theta_dot", "tip"]).select(inputs=["tau"])

    def zoh(a, b, t):
        n, m = a.shape[0], b.shape[1]
        z = np.zeros((n + m, n + m))
        z[:n, :n], z[:n, n:] = a * t, b * t
        e = linalg.expm(z)
        return e[:n, :n], e[:n, n:]

    pa, pb = zoh(plant.a, plant.b, ts)
    ka, kb = zoh(np.array(law_ss[0]), np.array(law_ss[1]), ts)
    kc, kd = np.array(law_ss[2]), np.array(law_ss[3])
    init = fq.lti(sc, outputs=["theta"])  # the paper's initial shape on the grid
    x = _initial_state(sc, init)
    xc = np.zeros(1)
    theta, tip = [], []
    for _ in range(res.t.size):
        y = plant.c @ x
        theta.append(y[0])
        tip.append(y[2])
        u = kc @ xc + kd @ y
        xc = ka @ xc + kb @ y
        x = pa @ x + pb @ u
    # Exact on both sides: what separates them is the two matrix
    # exponentials (the core's of dt, SciPy's of Ts; each exact to about
    # 1e-12 per step), accumulated over 1000 periods of lightly damped modes,
    # on the scale of the state (the initial tip, 0.088 m): 2.5e-8 of it
    # measured. An error of the loop's timing is far above that: the law's
    # state one period ahead moves the tip by 5e-3 of the scale, its state
    # advanced over dt instead of Ts by 0.15.
    scale = np.abs(res.tip).max()
    np.testing.assert_allclose(res.theta, theta, rtol=0, atol=1e-7 * scale)
    np.testing.assert_allclose(res.tip, tip, rtol=0, atol=1e-7 * scale)


def test_the_continuous_loop_converges_to_the_exports_closed_loop():
    """A static law in the continuous-time loop (closed implicitly over
    every step) against the export's continuous closed loop x' = (A + B K C)
    x + B k_d theta_d: the plant steps exactly, the loop is backward Euler in
    the control, so the error is first order in dt."""
    base = REST_PID.replace(disturbance=fq.NoDisturbance(), t_end=2.0)
    law = fq.LinearController.gain(
        [-20.0, 20.0, -5.0, 3.0], ["theta", "theta_d", "theta_dot", "tip"]
    )
    plant = fq.lti(base, outputs=["theta", "theta_dot", "tip"]).select(inputs=["tau"])
    d = np.array(law.d)
    a = plant.a + plant.b @ d[None, [0, 2, 3]] @ plant.c
    b = plant.b * d[1]
    x0 = _initial_state(base, plant)
    errors = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        res = fq.simulate(base.replace(controller=law, dt=dt, stride=int(round(1e-2 / dt))))
        _, y, _ = signal.lsim(
            (a, b, plant.c, np.zeros((3, 1))), np.full(res.t.size, base.theta_d), res.t, X0=x0
        )
        errors.append(np.abs(y[:, 2] - res.tip).max() / np.abs(res.tip).max())
    # First order: each halving of dt halves the error (2.11 and 2.07
    # measured), 0.095 % of max |tip| at dt = 2.5e-4 s.
    for coarse, fine in itertools.pairwise(errors):
        assert 1.8 < coarse / fine < 2.3
    assert errors[-1] < 2e-3


def _initial_state(sc: fq.Scenario, model: fq.LTI) -> np.ndarray:
    """The scenario's initial state (a polynomial at rest) in the export's
    coordinates: deflection and slope of each node."""
    init = sc.initial
    assert isinstance(init, fq.PolynomialState) and init.theta == 0.0
    z = fq.config.grid(sc.n_nodes, sc.plant.L)
    poly = np.polynomial.Polynomial(init.alpha)
    x = np.zeros(model.n_states)
    for i in range(1, sc.n_nodes + 1):
        x[model.states.index(f"alpha_{i}")] = poly(z[i])
        x[model.states.index(f"alpha_z_{i}")] = poly.deriv()(z[i])
    return x


def test_a_python_control_design_runs_as_a_controller():
    control = pytest.importorskip("control")
    sc = REST_PID.replace(t_end=3.0)
    # Pole placement on the rigid mode and mode 1, from theta, theta_d, tip
    # through an observer: a dynamic law with four states.
    model = fq.lti(sc, outputs=["theta", "tip"], modes=1).select(inputs=["tau"])
    a, b = model.a, model.b
    k = control.place(a, b, [-8, -9, -40 + 30j, -40 - 30j])
    c = model.c
    ell = control.place(a.T, c.T, [-60, -70, -80 + 40j, -80 - 40j]).T
    # x_hat' = (A - B K - L C) x_hat + L (y - y_d); u = -K x_hat, with y - y_d
    # = (theta - theta_d, tip): inputs (theta, theta_d, tip).
    sel = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    law = control.ss(a - b @ k - ell @ c, ell @ sel, -k, np.zeros((1, 3)))
    ctl = fq.LinearController.from_system(law, inputs=["theta", "theta_d", "tip"])
    assert len(ctl.a) == 4
    res = fq.simulate(sc.replace(controller=ctl))
    # The design tracks theta_d on the full PDE.
    assert abs(res.theta[-1] - sc.theta_d) < 0.02 * sc.theta_d
    # A transfer function is realised first: a PD filter.
    tf = control.tf([-5.0, -20.0], [0.01, 1.0])
    pd = fq.LinearController.from_system(tf, inputs=["theta"])
    assert len(pd.a) == 1 and len(pd.d) == 1
    disc = fq.LinearController.from_system(control.c2d(tf, 1e-3), inputs=["theta"])
    assert disc.period == pytest.approx(1e-3)


def test_scipy_systems_are_realised_with_their_transfer_function():
    tf = signal.TransferFunction([-5.0, -20.0], [0.01, 1.0])
    law = fq.LinearController.from_system(tf, inputs=["theta"])
    assert law.period is None
    a, b = np.array(law.a), np.array(law.b)
    c, d = np.array(law.c), np.array(law.d)
    for w in (1.0, 100.0, 1e4):
        s = 1j * w
        g = c @ np.linalg.solve(s * np.eye(len(a)) - a, b[:, 0]) + d[0]
        assert g == pytest.approx((-5.0 * s - 20.0) / (0.01 * s + 1.0), rel=1e-12)
    disc = fq.LinearController.from_system(tf.to_discrete(1e-3), inputs=["theta"])
    assert disc.period == 1e-3
    ss = signal.StateSpace([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    assert fq.LinearController.from_system(ss, inputs=["tip"]).a == ((0.0, 1.0), (0.0, 0.0))


def test_saved_to_toml_and_run_again_bit_for_bit(tmp_path):
    sc = REST_PID.replace(controller=_pid_as_linear(20.0, 1.0, 5.0), t_end=0.5)
    path = tmp_path / "s.toml"
    sc.save(path)
    back = fq.Scenario.load(path)
    assert back == sc
    np.testing.assert_array_equal(fq.simulate(back).theta, fq.simulate(sc).theta)
    gain = sc.replace(controller=fq.LinearController.gain([-20.0, -5.0], ["theta", "theta_dot"]))
    gain.save(path)
    assert fq.Scenario.load(path) == gain


def test_sweeps_run_it_in_the_core_like_any_controller():
    sc = REST_PID.replace(controller=_pid_as_linear(20.0, 1.0, 5.0), t_end=1.0)
    df = fq.sweep(sc, {"controller.d.1": [-10.0, -20.0, -30.0]}, progress=False)
    assert list(df["status"]) == ["ok"] * 3
    for d1, overshoot in zip((-10.0, -20.0, -30.0), df["overshoot_pct"], strict=True):
        one = fq.simulate(sc.set("controller.d.1", d1))
        assert one.metrics()["overshoot_pct"] == overshoot


def test_bad_laws_are_refused_before_a_run():
    with pytest.raises(fq.InvalidParameterError, match="theta_dot") as e:
        fq.LinearController.gain([1.0], ["thetadot"])
    assert e.value.name == "controller.inputs.1"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController(inputs=("theta",), d=(1.0, 2.0)).validate()
    assert e.value.name == "controller.d"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController(inputs=("theta",), a=((0.0, 1.0),), b=((1.0,),), c=(1.0,),
                            d=(0.0,)).validate()  # fmt: skip
    assert e.value.name == "controller.a.1"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController.from_system(([[0.0]], [[1.0]], [[1.0]], [[0.0]]), ["theta", "tip"])
    assert e.value.name == "controller.inputs"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController.from_system(
            ([[0.0]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]]), ["theta"]
        )
    assert e.value.name == "system"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController.from_system("pid", ["theta"])
    assert e.value.name == "system"
    # A discrete law whose period is not the loop's.
    disc = fq.LinearController(inputs=("theta",), a=((0.5,),), b=((1.0,),), c=(1.0,),
                               d=(0.0,), period=1e-3)  # fmt: skip
    for ts in (None, 2e-3):
        sc = REST_PID.replace(controller=disc, ts=ts)
        with pytest.raises(fq.InvalidParameterError, match="ts") as e:
            sc.validate()
        assert e.value.name == "controller.period"
        with pytest.raises(fq.InvalidParameterError):
            fq.simulate(sc)
    fq.simulate(REST_PID.replace(controller=disc, ts=1e-3, t_end=0.1))


def test_discrete_law_of_unspecified_period_is_refused():
    control = pytest.importorskip("control")
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.LinearController.from_system(control.ss([[0.5]], [[1]], [[1]], [[0]], True), ["tip"])
    assert e.value.name == "controller.period"


try:
    import dask.distributed as distributed
except ImportError:  # pragma: no cover - dask is in the test extra
    distributed = None


@pytest.mark.slow
@pytest.mark.skipif(distributed is None, reason="dask[distributed] not installed")
def test_on_dask_as_in_process():
    sc = REST_PID.replace(controller=_pid_as_linear(20.0, 1.0, 5.0), t_end=1.0)
    space = {"controller.d.1": ("uniform", -30.0, -10.0)}
    local = fq.sweep(sc, space, n=4, seed=3, progress=False)
    with local_cluster(1) as client:
        remote = fq.sweep(sc, space, n=4, seed=3, chunk_size=2, client=client, progress=False)
    np.testing.assert_array_equal(
        local["overshoot_pct"].to_numpy(), remote["overshoot_pct"].to_numpy()
    )
