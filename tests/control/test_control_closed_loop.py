"""Closed-loop runs of the controllers through the actuator chain
(docs/user_guide/model.md, sections 2-3): steady errors of the PID baseline with and without
the dead zone, boundedness of the proposed and adaptive laws over the paper's
run, sampled-data control, Python-written controllers, and validation.
"""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError

THETA_D = math.radians(15.0)
KP, KI, KD = 20.0, 0.01, 5.0  # paper's PID gains (Section IV)
L = fq.PlantParams().L

SERIES = ("t", "theta", "theta_dot", "tip", "energy", "tau", "u_d", "v", "theta_n")


def _paper_scenario(**changes) -> fq.Scenario:
    """Paper plant, initial shape and disturbance, theta_d = 15 deg, 10 s."""
    sc = fq.Scenario(theta_d=THETA_D, t_end=10.0, store_profile=False)
    return sc.replace(**changes)


def _moment(t: np.ndarray) -> np.ndarray:
    """Disturbance moment about the hub M(t) = Int_0^L z F(z, t) dz for the
    paper's F = [0.6 + sin(pi z t) + sin(2 pi z t) + sin(3 pi z t)] z/100,
    by the trapezoidal rule on a fine grid (independent of the package)."""
    z = np.linspace(0.0, L, 1001)
    zt = np.pi * z[None, :] * np.asarray(t)[:, None]
    f = (0.6 + np.sin(zt) + np.sin(2 * zt) + np.sin(3 * zt)) * z[None, :] / 100.0
    return np.trapezoid(z[None, :] * f, z, axis=1)


# Bound of |M(t)|: |F| <= 3.6 z/100, so |M| <= 3.6/100 * L^3/3.
M_BOUND = 3.6 / 100.0 * L**3 / 3.0


def _integral(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal Int_0^t x."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(t))])


# ----------------------------------------------------------------- PID


def test_pid_on_ideal_chain_settles_to_theta_d_with_the_static_moment_error():
    r = fq.simulate(_paper_scenario(controller=fq.PIDController(KP, KI, KD)))
    last = r.t >= r.t[-1] - 1.0
    assert np.all(np.abs(r.theta_n[last]) < 2e-3)
    # Steady state: summing the beam equation times z over the link and adding
    # the hub equation gives, for the continuum, (I + rho Int z^2) theta_tt +
    # Int rho z alpha_tt = tau - c Int z kappa_t + Int z F; at rest
    # tau = -M with M = Int z F dz. With tau = -kp theta_n - ki Int theta_n
    # (kd theta_t averages out) the static error is
    #     theta_n = (M - ki Int theta_n) / kp.
    # The mean of M over the last second is only ~6e-5 N m, so M/kp ~ 3e-6
    # rad; the integral term is NOT negligible although ki is tiny: the
    # integral mode moves on the time scale kp/ki = 2000 s, so the integral
    # stays at its transient value ~ -theta_d kd/kp (the slow closed-loop
    # pole is kp/kd = 4 /s), about -0.065 rad s, and ki*that/kp ~ -3e-5 rad
    # dominates the estimate.
    m_mean = float(np.mean(_moment(r.t[last])))
    i_mean = float(np.mean(_integral(r.t, r.theta_n)[last]))
    assert abs(i_mean + THETA_D * KD / KP) < 0.05 * THETA_D * KD / KP
    assert abs(KI * i_mean) > 5.0 * abs(m_mean)  # the integral term dominates
    estimate = (m_mean - KI * i_mean) / KP
    mean_err = float(np.mean(r.theta_n[last]))
    # The moment oscillates at a few rad/s (not quasi-static for the 4 /s pole)
    # and the flexible modes add their own share, so agree to 25%.
    assert mean_err == pytest.approx(estimate, rel=0.25)
    # Both far below the 2e-3 rad required above.
    assert abs(estimate) < 2e-4


def test_pid_with_dead_zone_steady_error_is_consistent_with_the_band():
    l1, l2 = 0.2, -0.2
    ideal = fq.simulate(_paper_scenario(controller=fq.PIDController(KP, KI, KD)))
    r = fq.simulate(
        _paper_scenario(controller=fq.PIDController(KP, KI, KD), dead_zone=fq.DeadZone(1.0, l1, l2))
    )
    last = r.t >= r.t[-1] - 2.0
    # While |u_d| <= l1 the hub gets no torque, so the loop rests anywhere
    # with |kp theta_n + ki Int theta_n| <= l1 (kd theta_t ~ 0 at rest); out
    # of the band the static balance is g(u_d -+ l) = -M. Either way
    #     |theta_n| <= (max(l1, -l2) + max|M|/g + ki max|Int theta_n|) / kp,
    # with max|M| <= 3.6/100 L^3/3 = 8.8e-4 N m: about 1.0e-2 rad here.
    i_max = float(np.max(np.abs(_integral(r.t, r.theta_n)[last])))
    bound = (max(l1, -l2) + M_BOUND / 1.0 + KI * i_max) / KP
    err = np.abs(r.theta_n[last])
    assert err.max() <= bound
    # ... and the band makes it larger than on the ideal chain.
    ideal_err = np.abs(ideal.theta_n[ideal.t >= ideal.t[-1] - 2.0])
    assert err.mean() > 3.0 * ideal_err.mean()
    assert err.max() > ideal_err.max()


# ------------------------------------------------- proposed / adaptive, 10 s


def _all_finite(r: fq.SimResult) -> None:
    for name in (*SERIES, "alpha", "work_tau", "work_damping", "work_disturbance", *r.outputs):
        a = r.series(name)
        assert a.size > 0, name
        assert np.all(np.isfinite(a)), name


@pytest.mark.parametrize(
    ("controller", "outputs"),
    [
        (fq.ProposedController(), ["u_a", "e1_hat", "I_hat", "r_hat", "T_hat"]),
        # The baseline has I_hat and T_hat only.
        (fq.AdaptiveController(), ["u_a", "T_hat", "I_hat"]),
    ],
    ids=["proposed", "adaptive"],
)
def test_law_with_paper_quantizer_and_dead_zone_keeps_every_signal_finite(controller, outputs):
    sc = fq.Scenario()
    r = fq.simulate(
        sc,
        controller=controller,
        quantizer=fq.HysteresisQuantizer(),
        dead_zone=fq.DeadZone(1.0, 0.2, -0.2),
        theta_d=THETA_D,
        t_end=10.0,
        energy_balance=True,
    )
    assert r.success and r.t[-1] == pytest.approx(10.0)
    assert r.n_steps == round(10.0 / sc.dt)
    assert r.alpha.shape == (r.t.size, sc.n_nodes + 1)
    assert list(r.outputs) == outputs
    _all_finite(r)
    if isinstance(controller, fq.ProposedController):
        assert r.n_switches > 0


# ------------------------------------------------------------ sampled data


def test_sampled_data_torque_is_piecewise_constant_over_each_control_period():
    sc = fq.Scenario()
    m = 10
    r = fq.simulate(
        sc,
        controller=fq.PIDController(KP, KI, KD),
        theta_d=THETA_D,
        t_end=0.3,
        ts=m * sc.dt,
        stride=1,
        store_profile=False,
    )
    assert r.ts == pytest.approx(m * sc.dt, rel=1e-12)
    n = r.t.size
    assert n == r.n_steps + 1
    np.testing.assert_allclose(r.t, np.arange(n) * sc.dt, rtol=0, atol=1e-12)
    assert r.n_updates == r.n_steps // m + 1
    for name in ("tau", "u_d", "v"):
        x = getattr(r, name)
        changes = np.flatnonzero(x[1:] != x[:-1]) + 1  # x[k] != x[k-1]
        assert np.all(changes % m == 0), f"{name} changes at steps {changes[changes % m != 0][:5]}"
        # ... and it does change at (almost) every update: the test has bite.
        assert changes.size >= r.n_updates - 2


@pytest.mark.parametrize(
    "chain",
    [
        {"controller": fq.PIDController(KP, KI, KD)},
        {
            "controller": fq.ProposedController(),
            "quantizer": fq.HysteresisQuantizer(),
            "dead_zone": fq.DeadZone(),
        },
    ],
    ids=["pid-ideal", "proposed-paper-chain"],
)
def test_continuous_reading_is_the_implicit_loop_and_sampling_converges_to_it(chain):
    # ts=None closes the loop implicitly (the torque of a step is the law at
    # the state it produces); ts=dt samples the law at the start of each
    # step. They are different discretisations of the same loop: their
    # difference shrinks as dt does (first order, the sampled loop's hold).
    sc = fq.Scenario(theta_d=THETA_D, t_end=0.5, stride=1, store_profile=False, **chain)

    def gap(dt: float) -> float:
        a = fq.simulate(sc, dt=dt, stride=int(round(1e-3 / dt)))
        b = fq.simulate(sc, dt=dt, ts=dt, stride=int(round(1e-3 / dt)))
        assert a.ts == b.ts == dt
        return float(np.max(np.abs(a.theta - b.theta)))

    coarse, fine = gap(1e-4), gap(1e-5)
    assert fine < 0.5 * coarse, (coarse, fine)
    assert fine < 1e-3


def test_a_pure_python_law_is_closed_like_the_built_ins_with_and_without_ts():
    # ts=None closes a pure Python law implicitly as it does PIDController,
    # ts=dt samples both every step: the same trajectories either way (the
    # integral is the law's state, advanced by the core).
    sc = fq.Scenario(theta_d=THETA_D, t_end=0.2)

    def law(m: fq.Measurement, x: tuple[float]) -> float:
        return -KP * (m.theta - m.theta_d) - KD * m.theta_dot - KI * x[0]

    ctl = fq.PythonController(
        law, rates=lambda m, x: (m.theta - m.theta_d,), states={"integral": 0.0}
    )
    gaps = []
    for ts in (None, sc.dt):
        a = fq.simulate(sc, ts=ts, controller=ctl)
        b = fq.simulate(sc, ts=ts, controller=fq.PIDController(KP, KI, KD))
        for name in (*SERIES, "integral"):
            np.testing.assert_allclose(
                a.series(name), b.series(name), rtol=1e-9, atol=1e-12, err_msg=name
            )
        gaps.append(a.theta)
    # The two loops differ, so the comparison tells them apart.
    assert np.max(np.abs(gaps[0] - gaps[1])) > 1e-5


# --------------------------------------------------------- Python controllers


class PyPID:
    """PID written in Python, with the core's rectangle rule: u from the
    current integral, then integral += theta_n * ts."""

    def __init__(self, kp: float, ki: float, kd: float) -> None:
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral = 0.0

    def law(self, m: fq.Measurement) -> float:
        theta_n = m.theta - m.theta_d
        u = -self.kp * theta_n - self.kd * m.theta_dot - self.ki * self.integral
        self.integral += theta_n * m.ts
        return u

    def reset(self) -> None:
        self.integral = 0.0


def _close(a: fq.SimResult, b: fq.SimResult, tol: float = 1e-10) -> bool:
    return all(
        np.allclose(getattr(a, k), getattr(b, k), rtol=tol, atol=tol)
        for k in ("theta", "theta_dot", "tip", "tau", "u_d", "v", "alpha")
    )


@pytest.mark.parametrize("ki", [KI, 5.0], ids=["paper-ki", "large-ki"])
@pytest.mark.parametrize("m", [1, 5], ids=["ts=dt", "ts=5dt"])
def test_python_pid_reproduces_pid_controller_trajectory(ki, m):
    sc = fq.Scenario(theta_d=THETA_D, t_end=1.0, ts=m * fq.Scenario().dt)
    ref = fq.simulate(sc, controller=fq.PIDController(KP, ki, KD))
    pid = PyPID(KP, ki, KD)
    ctl = fq.PythonController(pid.law, reset=pid.reset)
    first = fq.simulate(sc, controller=ctl)
    assert _close(first, ref)
    assert first.n_updates == ref.n_updates
    # A second run with the same object: reset() must clear the integral.
    assert pid.integral != 0.0
    second = fq.simulate(sc, controller=ctl)
    assert _close(second, ref)
    if ki > 1.0:
        # Without reset the stale integral shows, so the comparison has bite.
        stale = fq.simulate(sc, controller=fq.PythonController(pid.law))
        assert not _close(stale, ref)


def test_python_controller_exception_propagates_as_the_original_exception():
    def law(m: fq.Measurement) -> float:
        if m.t >= 0.05:
            return 1.0 / 0.0
        return 0.0

    sc = fq.Scenario(theta_d=THETA_D, t_end=0.2)
    with pytest.raises(ZeroDivisionError) as ei:
        fq.simulate(sc, controller=fq.PythonController(law))
    assert type(ei.value) is ZeroDivisionError
    assert any(entry.name == "law" for entry in ei.traceback)
    # What was recorded before the failure travels with it.
    partial = ei.value.partial
    assert isinstance(partial, fq.SimResult) and not partial.success
    assert partial.t[-1] < 0.05 + 1e-12

    boom = ZeroDivisionError("from the law")

    def law2(m: fq.Measurement) -> float:
        raise boom

    with pytest.raises(ZeroDivisionError) as ei:
        fq.simulate(sc, controller=fq.PythonController(law2))
    assert ei.value is boom
    # The interpreter and the core are still usable afterwards.
    assert fq.simulate(sc, t_end=0.01, controller=fq.PythonController(lambda m: 0.0)).success


# -------------------------------------------------------------- validation

_NAN = math.nan


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"ts": 1.5e-4}, "ts"),  # dt = 1e-4
        ({"ts": 0.5e-4}, "ts"),
        ({"ts": 10.3e-4}, "ts"),
        ({"ts": 0.0}, "ts"),
        ({"ts": -1e-3}, "ts"),
        ({"ts": _NAN}, "ts"),
        ({"ts": math.inf}, "ts"),
        ({"controller": fq.PIDController(kp=_NAN)}, "controller.kp"),
        ({"controller": fq.PIDController(ki=_NAN)}, "controller.ki"),
        ({"controller": fq.PIDController(kd=_NAN)}, "controller.kd"),
        ({"controller": fq.ProposedController(k=_NAN)}, "controller.k"),
        ({"controller": fq.ProposedController(k_theta=_NAN)}, "controller.k_theta"),
        (
            {"controller": fq.ProposedController(mu=(_NAN, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1))},
            "controller.mu.1",
        ),
        (
            {"controller": fq.ProposedController(mu=(1.0, 0.01, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1))},
            "controller.mu.3",
        ),
        (
            {"controller": fq.ProposedController(mu=(1.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, -0.1))},
            "controller.mu.8",
        ),
        (
            {"controller": fq.ProposedController(mu=(1.0, 0.01, 0.1, 0.1, _NAN, 0.1, 0.1, 0.1))},
            "controller.mu.5",
        ),
        ({"controller": fq.AdaptiveController(k=_NAN)}, "controller.k"),
        ({"controller": fq.AdaptiveController(a3=0.0)}, "controller.a3"),
    ],
)
def test_bad_input_raises_invalid_parameter_naming_it(changes, name):
    with pytest.raises(InvalidParameterError) as ei:
        fq.simulate(fq.Scenario(t_end=0.01), **changes)
    assert ei.value.name == name
    assert isinstance(ei.value, ValueError)


# --------------------------------------------------------------- estimates


def test_recorded_estimates_at_t0_are_the_initial_estimates():
    sc = fq.Scenario(theta_d=THETA_D, t_end=0.01)
    r = fq.simulate(sc, controller=fq.ProposedController())
    assert r.t[0] == 0.0
    names = ["e1_hat", "I_hat", "r_hat", "T_hat"]

    def first(r: fq.SimResult) -> list[float]:
        return [float(r.outputs[n][0]) for n in names]

    assert first(r) == [1.0, 0.0, 0.0, 0.0]
    init = {"e1_hat0": 0.7, "i_hat0": 0.011, "r_hat0": -0.02, "t_hat0": 0.03}
    r = fq.simulate(sc, controller=fq.ProposedController(**init))
    assert first(r) == [0.7, 0.011, -0.02, 0.03]
    # ... and they then move (the estimates are live, not a constant copy).
    assert all(r.outputs[n][-1] != r.outputs[n][0] for n in names)
    # Adaptive baseline: I_hat and T_hat only.
    r = fq.simulate(sc, controller=fq.AdaptiveController(t_hat0=0.4, i_hat0=-0.3))
    assert (r.I_hat[0], r.T_hat[0]) == (-0.3, 0.4)
    assert "e1_hat" not in r.outputs and "r_hat" not in r.outputs
    # PID has no estimates and no u_a, only its integral (0 at t = 0).
    r = fq.simulate(sc, controller=fq.PIDController())
    assert list(r.outputs) == ["integral"] and r.integral[0] == 0.0
    with pytest.raises(AttributeError, match="no signal 'u_a'.*integral"):
        _ = r.u_a
