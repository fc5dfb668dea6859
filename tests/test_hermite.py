"""Verification of the Hermite cubic element discretisation.

The same checks as for the finite differences (test_plant_verification.py),
against solutions whose error is known: the exact continuum frequencies, the
exactness of cubic elements for a polynomially loaded static beam, the
discrete energy identity of the trapezoidal rule, the rigid-body limit, the
other time integrator and the finite-difference solution on a fine grid.
"""

from __future__ import annotations

import sys
from pathlib import Path

import flexquant as fq
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_modes import exact_frequencies  # noqa: E402

PAPER = fq.PlantParams()
H = "hermite"


def exact(count: int, clamped: bool) -> np.ndarray:
    p = PAPER
    return exact_frequencies(p.L, p.EI, p.T, p.I, p.rho, count=count, clamped_hub=clamped)


def errors(n: int, clamped: bool, count: int = 5) -> np.ndarray:
    w = fq.natural_frequencies(PAPER, n, count, clamped_hub=clamped, discretization=H)
    ref = exact(count, clamped)
    return np.abs(w - ref) / ref


@pytest.mark.parametrize("clamped", [False, True], ids=["free_hub", "clamped_hub"])
def test_five_modes_on_sixteen_elements(clamped):
    e = errors(16, clamped)
    # Measured 1.3e-7 (mode 1) to 4.1e-4 (mode 5) with a free hub; the FD grid
    # needs N = 100 for 2.4e-3 on mode 5.
    assert e[0] < 1e-6 and np.all(e < 1e-3), e


@pytest.mark.parametrize("clamped", [False, True], ids=["free_hub", "clamped_hub"])
def test_fourth_order_convergence_of_the_frequencies(clamped):
    e8, e16, e32 = (errors(n, clamped, 3) for n in (8, 16, 32))
    orders = np.array([np.log2(e8 / e16), np.log2(e16 / e32)])
    # Cubic elements: eigenvalue errors O(h^4), so orders in [3.7, 4.3].
    np.testing.assert_allclose(orders, 4.0, atol=0.3, err_msg=f"observed orders {orders}")


def test_energy_conserved_without_damping_and_input():
    res = fq.simulate(
        plant=fq.PlantParams(c=0.0), n_nodes=16, dt=5e-4, t_end=10.0, discretization=H,
        disturbance=fq.NoDisturbance(), controller=fq.NoControl(), store_profile=False,
    )  # fmt: skip
    drift = np.max(np.abs(res.energy - res.energy[0])) / res.energy[0]
    # The trapezoid conserves the discrete energy exactly: round-off only.
    assert drift < 1e-8, f"relative energy drift {drift:.3e}"


def test_recorded_works_close_the_implicit_balance():
    res = fq.simulate(
        n_nodes=16, dt=5e-4, t_end=10.0, discretization=H, disturbance=fq.SineDisturbance(),
        controller=fq.OpenLoop(0.05), energy_balance=True, store_profile=False,
    )  # fmt: skip
    r = res.energy - res.energy[0] - (res.work_tau - res.work_damping + res.work_disturbance)
    rel = np.max(np.abs(r)) / np.max(np.abs(res.energy))
    # Exact identity of the scheme with the work-consistent loads: round-off of 2e4 steps.
    assert rel < 1e-8, f"balance residual {rel:.3e}"
    for name in ("work_tau", "work_damping", "work_disturbance"):
        assert np.max(np.abs(getattr(res, name))) > 1e-3 * np.max(res.energy), name


@pytest.mark.parametrize("n", [4, 8])
def test_static_tip_under_uniform_load_is_exact(n):
    """Cubic elements reproduce the nodal values of a beam under a polynomial
    load exactly (the Green's function of EI d^4/dz^4 is piecewise cubic), so
    even four elements give q L^4 / (8 EI) up to the settled transient."""
    q, t_end = 0.1, 3.0
    plant = fq.PlantParams(T=0.0, I=1e8, c=5.0)  # clamped hub, every mode damped
    ref = q * plant.L**4 / (8 * plant.EI)
    res = fq.simulate(
        plant=plant, n_nodes=n, dt=1e-3, t_end=t_end, stride=100, discretization=H,
        initial=fq.InitialState.rest(), controller=fq.NoControl(),
        disturbance=fq.SeparableDisturbance(profile=q, series=[1.0, 1.0], dt=t_end),
    )  # fmt: skip
    # The FD grid is off by 2.4e-4 at N = 64; here only the exp(-25 t) remnant.
    assert abs(res.tip[-1] / ref - 1) < 1e-6, res.tip[-1] / ref - 1


def test_rigid_body_acceleration():
    tau0 = 0.01
    plant = fq.PlantParams(EI=1e4, c=0.0)
    res = fq.simulate(
        plant=plant, n_nodes=8, dt=5e-4, t_end=2.0, stride=1, discretization=H,
        initial=fq.InitialState.rest(), disturbance=fq.NoDisturbance(),
        controller=fq.OpenLoop(tau0), store_profile=False,
    )  # fmt: skip
    acc = 2 * np.polynomial.polynomial.polyfit(res.t, res.theta, 2)[2]
    # The elements integrate rho Int z^2 exactly; what remains is the stiff
    # arm's small elastic ripple in the quadratic fit.
    np.testing.assert_allclose(acc, tau0 / plant.rigid_inertia, rtol=1e-3)


def test_explicit_and_implicit_agree_to_second_order():
    """From rest under the paper's smooth F both schemes are second order in
    dt: their gap shrinks about 4x per halving of both steps."""
    n = 8
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=H)
    ts = np.linspace(0.0, 1.0, 2001)
    gaps = []
    for frac, dt_imp in ((0.5, 2e-5), (0.25, 1e-5)):
        tips = []
        for scheme, dt in (("explicit", frac * dt_max), ("implicit", dt_imp)):
            r = fq.simulate(
                n_nodes=n, dt=dt, t_end=1.0, scheme=scheme, stride=1, discretization=H,
                initial=fq.InitialState.rest(), controller=fq.NoControl(),
                disturbance=fq.SineDisturbance(), store_profile=False,
            )  # fmt: skip
            tips.append(np.interp(ts, r.t, r.tip))
        gaps.append(np.sqrt(np.mean((tips[0] - tips[1]) ** 2)) / np.max(np.abs(tips[1])))
    assert gaps[0] < 1e-5 and gaps[1] < gaps[0] / 3.0, gaps


def test_agrees_with_fine_finite_differences():
    """Two independent discretisations converge to the same trajectory: the
    paper's uncontrolled run on 32 elements against N = 256 finite differences
    (whose own tip error is about 0.4%, dominated by its O(h^2) mode drift)."""
    base = fq.scenarios.paper("none").replace(
        scheme="implicit", dt=2e-5, stride=50, store_profile=False
    )
    herm = fq.simulate(base.replace(discretization=H, n_nodes=32))
    fd = fq.simulate(base.replace(n_nodes=256))
    rms = np.sqrt(np.mean((herm.tip - fd.tip) ** 2)) / np.max(np.abs(fd.tip))
    assert rms < 6e-3, rms
    np.testing.assert_allclose(herm.theta, fd.theta, atol=1e-3 * np.max(np.abs(fd.theta)))


def test_slopes_from_differences_match_exact_slopes():
    """Nodal initial data without slopes: the core estimates them by
    second-order differences, exact for the paper's quadratic shape."""
    common = dict(n_nodes=16, dt=1e-4, t_end=1.0, discretization=H, store_profile=False)
    exact_slopes = fq.simulate(initial=fq.InitialState(), **common)
    nodal = fq.simulate(initial=fq.InitialState(alpha_nodes=lambda z: 0.5 * z**2), **common)
    np.testing.assert_allclose(nodal.tip, exact_slopes.tip, rtol=0, atol=1e-12)


def test_profile_has_the_nodal_deflections():
    res = fq.simulate(n_nodes=8, dt=1e-4, t_end=0.01, discretization=H)
    assert res.alpha.shape[1] == 9
    np.testing.assert_allclose(res.alpha[0], 0.5 * res.z**2, atol=1e-15)
    np.testing.assert_allclose(res.alpha[:, -1], res.tip)


def test_bad_discretization_is_named():
    with pytest.raises(fq.InvalidParameterError, match="discretization"):
        fq.natural_frequencies(PAPER, 8, discretization="spectral")
    with pytest.raises(fq.FlexquantError, match="discretization"):
        fq.simulate(discretization="spectral", t_end=0.01)


def test_initial_slope_at_the_clamp_is_refused():
    with pytest.raises(fq.InvalidParameterError, match=r"initial\.alpha\.2"):
        fq.simulate(initial=fq.InitialState(alpha_poly=(0.0, 0.1)), t_end=0.01)
    with pytest.raises(fq.InvalidParameterError, match=r"initial\.alpha_dot\.2"):
        fq.simulate(initial=fq.InitialState(alpha_dot_poly=(0.0, 0.1)), t_end=0.01)
