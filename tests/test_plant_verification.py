"""Verification of the plant model and its two time integrators.

Each check compares the simulator with a solution whose own error is known:
the exact continuum frequencies (``reference_modes``), the trapezoidal rule's
period error, the exact power balance of the discrete system, the rigid-body
and static limits, and the other time integrator. Tolerances are stated with
their reason next to every assertion.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError, UnstableStepError
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_modes import exact_frequencies  # noqa: E402

PAPER = fq.PlantParams()
#: This module verifies the finite differences (Hermite elements: test_hermite.py).
FD = "finite_difference"
CLAMP_I = 1e8  # hub inertia that emulates a clamped hub (with theta(0) = theta_dot(0) = 0)


def exact(plant: fq.PlantParams, count: int = 5, clamped: bool = False) -> np.ndarray:
    return exact_frequencies(
        plant.L, plant.EI, plant.T, plant.I, plant.rho, count=count, clamped_hub=clamped
    )


def mode_errors(n: int, clamped: bool, count: int = 5) -> np.ndarray:
    w = fq.natural_frequencies(PAPER, n, count, clamped_hub=clamped, discretization=FD)
    return np.abs(w - exact(PAPER, count, clamped)) / exact(PAPER, count, clamped)


def weights(n: int, L: float) -> np.ndarray:
    """Trapezoidal weights of nodes 0..N as the core uses them (node 0 carries no unknown)."""
    w = np.full(n + 1, L / n)
    w[0] = 0.0
    w[-1] = 0.5 * L / n
    return w


def paper_force(z: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The paper's F(z, t) on a (t, z) grid."""
    zt = np.pi * np.outer(t, z)
    return (0.6 + np.sin(zt) + np.sin(2 * zt) + np.sin(3 * zt)) * z[None, :] / 100.0


def balance_residual(res: fq.SimResult) -> float:
    """max |E(t) - E(0) - (W_tau - W_damp + W_dist)| / max |E| from the recorded works."""
    r = res.energy - res.energy[0] - (res.work_tau - res.work_damping + res.work_disturbance)
    return float(np.max(np.abs(r)) / np.max(np.abs(res.energy)))


# ------------------------------------------------------------ 1. mode frequencies


@pytest.mark.parametrize("clamped", [False, True], ids=["free_hub", "clamped_hub"])
def test_five_modes_at_100_nodes(clamped):
    w = fq.natural_frequencies(PAPER, 100, 5, clamped_hub=clamped, discretization=FD)
    ref = exact(PAPER, 5, clamped)
    # 0.3% is the bound for modes 1-5 at N = 100 (mode 5, the worst, is ~0.24% for h^2).
    np.testing.assert_allclose(
        w, ref, rtol=3e-3, err_msg=f"relative errors {np.abs(w - ref) / ref}"
    )


def test_first_mode_on_default_grid():
    sc = fq.Scenario()
    w = fq.natural_frequencies(PAPER, sc.n_nodes, 1, discretization=sc.discretization)
    ref = exact(PAPER, 1)
    # The defaults (16 Hermite elements) give 1.3e-7; 1e-6 leaves room for
    # round-off in the characteristic-equation root. (FD at N = 64: 1.8e-4.)
    np.testing.assert_allclose(
        w, ref, rtol=1e-6, err_msg=f"{sc.n_nodes} {sc.discretization}: {w[0] / ref[0] - 1}"
    )


@pytest.mark.parametrize("clamped", [False, True], ids=["free_hub", "clamped_hub"])
def test_observed_order_of_mode_frequencies(clamped):
    e25, e50, e100 = (mode_errors(n, clamped, 3) for n in (25, 50, 100))
    orders = np.array([np.log2(e25 / e50), np.log2(e50 / e100)])
    # The stencil is second order: observed orders must lie in [1.8, 2.2] (issue's band).
    np.testing.assert_allclose(
        orders, 2.0, atol=0.2, err_msg=f"observed orders (rows 25/50, 50/100; modes 1-3): {orders}"
    )


# ------------------------------------------------------------ 2. free vibration


def fit_cosines(t: np.ndarray, y: np.ndarray, w0: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares fit y ~ sum_k A_k cos(w_k t) with free w_k (variable projection).

    Cosines only: the trapezoidal rule is time-reversible and the run starts at
    rest, so every discrete mode is an even function of the step index.
    Returns the fitted frequencies and the relative RMS misfit.
    """

    def resid(w):
        c = np.cos(np.outer(t, w))
        a, *_ = np.linalg.lstsq(c, y, rcond=None)
        return c @ a - y

    sol = least_squares(resid, w0, x_scale=w0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol.x, float(np.sqrt(np.mean(sol.fun**2)) / np.max(np.abs(y)))


def fft_peak(t: np.ndarray, y: np.ndarray) -> float:
    """Angular frequency of the largest Hann-windowed, 16x zero-padded FFT peak."""
    dt = t[1] - t[0]
    n = y.size
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), 16 * n))
    return float(2 * np.pi * np.fft.rfftfreq(16 * n, dt)[np.argmax(spec)])


@pytest.mark.parametrize("dt", [1e-4, 1e-3])
@pytest.mark.parametrize("clamped", [False, True], ids=["free_hub", "clamped_hub"])
def test_free_vibration_frequency(clamped, dt):
    n = 32
    plant = fq.PlantParams(c=0.0, I=CLAMP_I if clamped else PAPER.I)
    w_grid = fq.natural_frequencies(plant, n, 5, clamped_hub=clamped, discretization=FD)
    w1 = w_grid[0]
    t_end = 20 * 2 * np.pi / w1  # ~20 periods of mode 1
    res = fq.simulate(
        discretization=FD,
        plant=plant,
        n_nodes=n,
        dt=dt,
        t_end=t_end,
        stride=1,
        initial=fq.InitialState(alpha_poly=(0.0, 0.0, 0.5)),
        disturbance=fq.NoDisturbance(),
        controller=fq.NoControl(),
    )
    period_err = (w1 * dt) ** 2 / 12  # trapezoid's relative frequency (period) error
    w_fft = fft_peak(res.t, res.tip)
    bin_rel = 2 * np.pi / res.t[-1] / w1
    # FFT estimate: within the period error plus one FFT bin (2 pi / T_run) of the grid's mode 1.
    assert abs(w_fft / w1 - 1) <= period_err + bin_rel, (w_fft, w1, bin_rel)
    w0 = np.concatenate([[w_fft], w_grid[1:]])  # mode 1 starts from the data, not from w1
    w_fit, misfit = fit_cosines(res.t, res.tip, w0)
    shift = 1 - w_fit[0] / w1
    trap = 1 - 2 / (w1 * dt) * np.arctan(w1 * dt / 2)  # exact trapezoid shift, ~(w dt)^2/12
    msg = (
        f"w_fit = {w_fit[0]:.10g}, w_grid = {w1:.10g}, shift = {shift:.4e}, "
        f"(w dt)^2/12 = {period_err:.4e}, trapezoid shift = {trap:.4e}, misfit = {misfit:.2e}"
    )
    # LS-fit estimate: within the period error plus 1e-6 (the fit's own bias is ~1e-8).
    assert abs(shift) <= period_err + 1e-6, msg
    if dt >= 1e-3:
        # Here the period error (5e-5 .. 9e-5) dominates the fit bias (~1e-7): the measured
        # shift must be the trapezoid's own, to 5% of itself.
        np.testing.assert_allclose(shift, trap, rtol=0.05, err_msg=msg)
    if not clamped:
        # The hub row conserves angular momentum (zero here), so the linear invariant
        # J_h theta + rho sum w z alpha is constant; the trapezoid keeps linear
        # invariants exactly, so only round-off (~1e-12 relative) remains.
        w = weights(n, plant.L)
        inv = (plant.I + plant.rho * np.sum(w * res.z**2)) * res.theta + plant.rho * res.alpha @ (
            w * res.z
        )
        np.testing.assert_allclose(
            inv,
            inv[0],
            rtol=0,
            atol=1e-10 * abs(inv[0]),
            err_msg="angular-momentum invariant drifts",
        )


# ------------------------------------------------------------ 3. energy


def test_energy_conserved_without_damping_and_input():
    res = fq.simulate(
        discretization=FD,
        plant=fq.PlantParams(c=0.0),
        n_nodes=64,
        dt=5e-4,
        t_end=10.0,
        disturbance=fq.NoDisturbance(),
        controller=fq.NoControl(),
        store_profile=False,
    )
    drift = np.max(np.abs(res.energy - res.energy[0])) / res.energy[0]
    # Issue's bound 1e-4: the trapezoid conserves E_h exactly, so only round-off remains.
    np.testing.assert_allclose(
        res.energy, res.energy[0], rtol=1e-4, err_msg=f"relative energy drift {drift:.3e}"
    )
    # Round-off bound: 2e4 steps with a stiffness-dominated solve (cond ~ (w_max dt)^2).
    assert drift < 1e-8, f"relative energy drift {drift:.3e} above round-off level"


def test_recorded_works_close_the_implicit_balance():
    """Paper set-up (damping, paper F, paper initial shape) with a constant torque: the
    recorded works use the step-mean velocity, the one the trapezoid's energy identity is
    written in, so E(t) - E(0) = W_tau - W_damp + W_dist holds to round-off."""
    res = fq.simulate(
        discretization=FD,
        n_nodes=64,
        dt=5e-4,
        t_end=10.0,
        disturbance=fq.SineDisturbance(),
        controller=fq.OpenLoop(0.05),
        energy_balance=True,
        store_profile=False,
    )
    r = balance_residual(res)
    # Round-off of 2e4 steps (the identity itself is exact); the issue only asks < 1e-3.
    assert r < 1e-8, f"implicit balance residual {r:.3e}"
    # The works are not trivially zero: each is a sizeable share of the energy scale.
    scale = np.max(np.abs(res.energy))
    for name in ("work_tau", "work_damping", "work_disturbance"):
        assert np.max(np.abs(getattr(res, name))) > 1e-3 * scale, name


def _explicit_balance_runs(initial: fq.InitialState, fractions=(0.8, 0.4, 0.2)) -> np.ndarray:
    n = 16
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=FD)
    return np.array(
        [
            balance_residual(
                fq.simulate(
                    discretization=FD,
                    n_nodes=n,
                    dt=f * dt_max,
                    t_end=2.0,
                    initial=initial,
                    scheme="explicit",
                    disturbance=fq.SineDisturbance(),
                    controller=fq.OpenLoop(0.05),
                    energy_balance=True,
                    stride=50,
                    store_profile=False,
                )
            )
            for f in fractions
        ]
    )


@pytest.mark.parametrize(
    "initial", [fq.InitialState(), fq.InitialState.rest()], ids=["paper_shape", "from_rest"]
)
def test_explicit_energy_balance_converges_under_refinement(initial):
    """Central differences conserve a modified energy, so the balance of E_h with the
    works holds only to O(dt^2): the residual must shrink like dt^2."""
    r = _explicit_balance_runs(initial)
    ratios = r[:-1] / r[1:]
    msg = f"residuals (dt = 0.8, 0.4, 0.2 dt_max) {r}, ratios per halving {ratios}"
    # Second order gives 4x per halving; 3x leaves room for the pre-asymptotic regime.
    assert np.all(ratios >= 3.0), msg
    assert r[-1] < 1e-3, msg


def test_discrete_power_balance_is_exact():
    """The trapezoid's own balance: with the step-mean velocity (kappa_{n+1}-kappa_n)/dt,
    E_{n+1} - E_n = tau dtheta - c dt sum w vbar^2 + dt sum w vbar (F_n + F_{n+1})/2 exactly."""
    n, dt = 32, 1e-3
    res = fq.simulate(
        discretization=FD,
        n_nodes=n,
        dt=dt,
        t_end=2.0,
        controller=fq.OpenLoop(0.05),
        disturbance=fq.SineDisturbance(),
        energy_balance=True,
        stride=1,
    )
    p = res.scenario.plant
    w = weights(n, p.L)
    kappa = res.kappa
    vbar = np.diff(kappa, axis=0) / dt
    f = paper_force(res.z, res.t)
    d_work = (
        res.tau[:-1] * np.diff(res.theta)
        - p.c * dt * (vbar**2 @ w)
        + dt * np.sum(w * vbar * 0.5 * (f[:-1] + f[1:]), axis=1)
    )
    resid = res.energy - res.energy[0] - np.concatenate([[0.0], np.cumsum(d_work)])
    rel = np.max(np.abs(resid)) / np.max(np.abs(res.energy))
    # Exact identity of the scheme: only round-off of 2000 steps (~1e-10 measured) may remain.
    assert rel < 1e-8, f"discrete balance residual {rel:.3e}"


# ------------------------------------------------------------ 4. rigid-body limit


@pytest.mark.parametrize("ei", [1e4, PAPER.EI], ids=["stiff", "paper_EI"])
def test_rigid_body_acceleration(ei):
    tau0 = 0.01
    plant = fq.PlantParams(EI=ei, c=0.0)  # c = 0: damping on kappa_t would brake the rotation
    res = fq.simulate(
        discretization=FD,
        plant=plant,
        n_nodes=32,
        dt=5e-4,
        t_end=2.0,
        stride=1,
        initial=fq.InitialState.rest(),
        disturbance=fq.NoDisturbance(),
        controller=fq.OpenLoop(tau0),
        store_profile=False,
    )
    acc = 2 * np.polynomial.polynomial.polyfit(res.t, res.theta, 2)[2]
    ref = tau0 / plant.rigid_inertia
    # 1%: the elastic oscillation excited by the torque step averages out of the quadratic fit
    # only approximately, and the grid's rho sum w z^2 differs from rho L^3/3 by O(h^2) (~2e-4).
    np.testing.assert_allclose(
        acc, ref, rtol=1e-2, err_msg=f"fitted {acc:.8g} vs {ref:.8g}: {acc / ref - 1:.2e}"
    )


# ------------------------------------------------------------ 5. static deflection


def test_static_uniform_load():
    q, t_end = 0.1, 3.0
    # T = 0, clamped hub; c = 5 damps every mode at c/(2 rho) = 25 1/s (mode 1 critically).
    plant = fq.PlantParams(T=0.0, I=CLAMP_I, c=5.0)
    ref = q * plant.L**4 / (8 * plant.EI)
    errs, drift = [], []
    for n in (16, 32, 64):
        res = fq.simulate(
            discretization=FD,
            plant=plant,
            n_nodes=n,
            dt=1e-3,
            t_end=t_end,
            stride=100,
            initial=fq.InitialState.rest(),
            controller=fq.NoControl(),
            disturbance=fq.SeparableDisturbance(profile=q, series=[1.0, 1.0], dt=t_end),
        )
        errs.append(abs(res.tip[-1] / ref - 1))
        drift.append(abs(res.tip[-1] - res.tip[-11]) / ref)  # change over the last 1 s
    errs = np.array(errs)
    msg = f"relative tip errors (N = 16, 32, 64) {errs}, last-second change {drift}"
    # Settled: the transient has decayed like exp(-25 t); 1e-5 is far above its remnant.
    assert max(drift) < 1e-5, msg
    # Issue's bound at N = 64 (O(h^2) gives ~2.4e-4).
    np.testing.assert_allclose(res.tip[-1], ref, rtol=1e-2, err_msg=msg)
    # Error must fall under refinement; an h^2 stencil gives ~4x per halving (>= 3x asked here).
    assert np.all(errs[:-1] / errs[1:] >= 3.0), msg


# ------------------------------------------------------------ 6. explicit vs implicit


def _tip_on(grid: np.ndarray, scheme: str, dt: float, n: int = 32, **kw) -> np.ndarray:
    res = fq.simulate(
        discretization=FD,
        n_nodes=n,
        dt=dt,
        t_end=float(grid[-1]),
        scheme=scheme,
        stride=1,
        controller=fq.NoControl(),
        store_profile=False,
        **kw,
    )
    return np.interp(grid, res.t, res.tip)


def _scheme_gaps(**kw) -> np.ndarray:
    n = 32
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=FD)
    grid = np.linspace(0.0, 1.0, 2001)
    gaps = []
    for frac, dt_imp in ((0.5, 2e-5), (0.25, 1e-5)):
        a = _tip_on(grid, "explicit", frac * dt_max, n, **kw)
        b = _tip_on(grid, "implicit", dt_imp, n, **kw)
        gaps.append(np.sqrt(np.mean((a - b) ** 2)) / np.max(np.abs(b)))
    return np.array(gaps)


def test_schemes_agree_on_paper_free_response():
    gaps = _scheme_gaps(initial=fq.InitialState(), disturbance=fq.SineDisturbance())
    msg = f"RMS tip difference / max|tip| at (0.5 dt_max, 2e-5) and (0.25 dt_max, 1e-5): {gaps}"
    # Issue's bound: 1% of the tip amplitude.
    assert gaps[0] < 1e-2, msg
    # Must shrink with dt. The paper shape violates the tip conditions and excites every grid
    # mode, so the unresolved high modes make the observed rate ~1st order (~2x): ask 1.5x.
    assert gaps[1] < gaps[0] / 1.5, msg


def test_schemes_agree_second_order_for_smooth_motion():
    gaps = _scheme_gaps(initial=fq.InitialState.rest(), disturbance=fq.SineDisturbance())
    # From rest under the smooth paper F both schemes are 2nd order: ~4x per halving, ask 3x.
    assert gaps[0] < 1e-5 and gaps[1] < gaps[0] / 3.0, f"gaps {gaps}"


# ------------------------------------------------------------ 7. explicit stability limit


@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_explicit_refuses_unstable_step(factor):
    n = 32
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=FD)
    dt = factor * dt_max
    with pytest.raises(UnstableStepError) as info:
        fq.simulate(n_nodes=n, dt=dt, t_end=0.01, scheme="explicit", discretization=FD)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.name == "dt"
    # The attributes carry the exact numbers.
    np.testing.assert_allclose([e.dt, e.dt_max], [dt, dt_max], rtol=1e-15)
    # The message prints both with 7 significant digits (Rust style, e.g. 6.857247e-5).
    printed = [float(x) for x in re.findall(r"=\s*([-+]?\d\.\d+e[-+]?\d+)", str(e))]
    for value in (dt, dt_max):
        assert any(abs(x / value - 1) < 1e-6 for x in printed), (value, str(e))


def test_explicit_limit_on_a_grid_beyond_the_dense_solve():
    """The limit comes from Lanczos on the banded operators: no node cap short
    of the core's MAX_NODES, and a 20000-node grid takes milliseconds (a dense
    solve of 20001 unknowns would take hours). omega_max = 2 / dt_max is within
    a few percent of the interior stencil's bound 4 sqrt(EI / rho) / h^2 (the
    boundary rows move it slightly)."""
    n = 20_000
    t0 = time.perf_counter()
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=FD)
    assert time.perf_counter() - t0 < 1.0
    h = PAPER.L / n
    symbol = 4.0 * np.sqrt(PAPER.EI / PAPER.rho) / h**2
    np.testing.assert_allclose(2.0 / dt_max, symbol, rtol=0.05)
    # Halving h quarters the limit (h^2 scaling), to the boundary rows' O(h) share.
    dt_fine = fq.explicit_dt_max(PAPER, 2 * n, discretization=FD)
    np.testing.assert_allclose(dt_fine, dt_max / 4, rtol=1e-3)


def test_eigen_solves_take_the_core_grid_limit():
    """The only node limit is the core's (exported as ``_core.MAX_NODES``)."""
    top = fq._core.MAX_NODES
    for f in (fq.explicit_dt_max, fq.natural_frequencies):
        with pytest.raises(InvalidParameterError, match=rf"`n_nodes`.*\[4, {top}\]"):
            f(PAPER, top + 1, discretization=FD)
    # Beyond the old dense cap of 2000 intervals: the first mode agrees with the
    # converged Hermite value to the rounding level of a 2500-interval grid
    # (eps (omega_max / omega_1)^2, a few 1e-4; see natural_frequencies).
    w_fd = fq.natural_frequencies(PAPER, 2500, 2, discretization=FD)
    w_ref = fq.natural_frequencies(PAPER, 64, 2, discretization="hermite")
    np.testing.assert_allclose(w_fd, w_ref, rtol=2e-3)


def test_explicit_runs_just_below_the_limit():
    n = 32
    dt = 0.99 * fq.explicit_dt_max(PAPER, n, discretization=FD)
    res = fq.simulate(
        n_nodes=n,
        dt=dt,
        t_end=0.05,
        scheme="explicit",
        controller=fq.NoControl(),
        discretization=FD,
    )
    # Stable: the tip stays within its initial magnitude 0.5 L^2 (plus 1% for the disturbance).
    assert np.all(np.isfinite(res.tip)) and np.max(np.abs(res.tip)) < 1.01 * 0.5 * PAPER.L**2
