"""The continuous-time loop closed implicitly over each step, the exponential
scheme, and the accuracy of the paper presets that use both."""

import flexquant as fq
import numpy as np
import pytest
from flexquant import scenarios


def rel_rms(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - ref) ** 2)) / np.max(np.abs(ref)))


def rest_set_half_width(sc: fq.Scenario) -> float:
    """How far from theta_d a loop through the dead zone can come to rest:
    the command stays inside the band |u| <= l1 for |theta_n| up to l1 over
    the law's position gain (PID kp; adaptive k_theta + k beta). A continuum
    of rest points, so where the hub stops depends on the last approach."""
    c, dz = sc.controller, sc.dead_zone
    if isinstance(c, fq.PIDController):
        return dz.l1 / c.kp
    if isinstance(c, fq.AdaptiveController):
        return dz.l1 / (c.k_theta + c.k * c.beta)
    return 0.0


@pytest.mark.parametrize("method", ["none", "pid", "adaptive", "proposed"])
def test_paper_presets_are_within_one_percent_of_the_converged_trajectory(method):
    # The preset (exponential scheme, dt = 2 ms, implicit loop) against the
    # same model at dt = 1e-4 s. At that step the exponential scheme's tip
    # trajectory agrees with dt = 1e-5 s to better than 0.03% for every
    # method (measured), so this reference is converged in time; the grid is
    # the same 16 elements (its own error, 0.3% against 48 elements, is in
    # docs/user_guide/model.md). Measured tip RMS errors: < 0.001% (none), 0.52% (PID), 0.39%
    # (adaptive), 0.36% (proposed).
    sc = scenarios.paper(method).replace(store_profile=False)
    ref = fq.simulate(sc, dt=1e-4, stride=20)
    res = fq.simulate(sc)
    assert np.allclose(res.t, ref.t)
    assert rel_rms(res.tip, ref.tip) < 0.01
    # The hub angle: within 1% of theta_d, plus, through the dead zone, the
    # rest set's half-width (measured differences: 1e-4 rad for the
    # proposed law, 0.0018 rad for PID against a bound of 0.010, 0.0084 rad
    # for the adaptive baseline against 0.042).
    bound = 0.01 * abs(sc.theta_d) + rest_set_half_width(sc)
    assert np.max(np.abs(res.theta - ref.theta)) <= max(bound, 1e-6)


def test_implicit_loop_converges_to_the_finely_sampled_loop():
    # The sampled loop converges (at first order, through its chattering) to
    # the same solution as the implicit one; at a step 1/800 of the preset's
    # it is within 0.1% of max |tip| of the preset over 2 s.
    sc = scenarios.paper("proposed").replace(t_end=2.0, store_profile=False)
    fine = fq.simulate(sc, scheme="implicit", dt=2.5e-6, ts=2.5e-6, stride=800)
    res = fq.simulate(sc)
    assert rel_rms(res.tip, fine.tip) < 0.005


def test_quantized_signal_of_the_implicit_loop_is_a_mixture_of_adjacent_levels():
    # On a jump of the staircase the torque of a step lies between two
    # adjacent outputs, and v is the same mixture of the two levels: every
    # recorded v is a level or lies between two consecutive levels, and the
    # torque is D(v) for the dead zone's map on the levels around it.
    sc = scenarios.paper("proposed").replace(t_end=3.0, stride=1)
    res = fq.simulate(sc)
    q = sc.quantizer
    levels = [0.0]
    for i in range(1, 30):
        u_i = q.u_min * q.eps ** (1 - i)
        levels += [u_i, u_i * (1 + q.delta)]
    levels = np.array(sorted(set(levels)))
    v = np.abs(res.v[1:])
    on_level = np.isclose(v[:, None], levels[None, :], rtol=1e-12, atol=1e-15).any(axis=1)
    assert on_level.any() and (~on_level).any()
    assert np.all(v <= levels[-1])
    dz = sc.dead_zone
    d = np.where(
        res.v > dz.l1, dz.g * (res.v - dz.l1), np.where(res.v < dz.l2, dz.g * (res.v - dz.l2), 0.0)
    )
    # Where both neighbouring levels lie on one side of the band, D is affine
    # between them and the mixture's torque is D(v) exactly.
    outside = (np.abs(res.v) > 0.22)[1:]
    np.testing.assert_allclose(res.tau[1:][outside], d[1:][outside], rtol=1e-9, atol=1e-12)


def test_exponential_scheme_refuses_large_grids_by_name():
    with pytest.raises(fq.errors.InvalidParameterError) as e:
        fq.simulate(fq.Scenario(scheme="exponential", n_nodes=65, t_end=0.01))
    assert e.value.name == "scheme"
    assert "128 beam unknowns" in str(e.value) and "implicit" in str(e.value)
    # 64 Hermite elements (128 unknowns) are the largest accepted grid.
    fq.simulate(fq.Scenario(scheme="exponential", n_nodes=64, t_end=0.002, dt=1e-3))


def test_the_default_scheme_names_itself_on_a_grid_too_large_for_it():
    # The default is the exact step; a grid beyond it is refused before any stepping, by the
    # parameter to change, and runs once scheme = "implicit" is set.
    assert fq.Scenario().scheme == "exponential"
    sc = fq.Scenario(n_nodes=100, t_end=0.001)
    with pytest.raises(fq.errors.InvalidParameterError) as e:
        fq.simulate(sc)
    assert e.value.name == "scheme" and 'scheme = "implicit"' in str(e.value)
    assert fq.simulate(sc, scheme="implicit").n_steps == 10


def test_exponential_and_trapezoidal_schemes_agree_as_dt_shrinks():
    # Same grid, same loop: the trapezoidal rule's difference from the exact
    # step falls as dt shrinks (measured 0.31% at 1e-4 s and 0.18% at 5e-5 s
    # over 1 s: slower than second order, because the grid's stiffest modes,
    # unresolved by the trapezoidal rule at these steps, add their own part).
    sc = scenarios.paper("pid").replace(
        t_end=1.0, store_profile=False, quantizer=None, dead_zone=None
    )
    exact = fq.simulate(sc, dt=1e-4, stride=10)
    errs = [
        rel_rms(fq.simulate(sc, scheme="implicit", dt=dt, stride=round(1e-3 / dt)).tip, exact.tip)
        for dt in (1e-4, 5e-5)
    ]
    assert errs[1] < 0.7 * errs[0], errs
    assert errs[0] < 0.005


def test_exponential_scheme_refuses_an_absurdly_long_step_by_name():
    # Its set-up would need hundreds of squarings only to overflow.
    with pytest.raises(fq.errors.InvalidParameterError) as e:
        fq.simulate(fq.Scenario(scheme="exponential", dt=100.0, t_end=100.0))
    assert e.value.name == "dt" and "use dt below" in str(e.value)
    fq.simulate(fq.Scenario(scheme="exponential", dt=0.05, t_end=0.1))


def test_open_loop_series_holds_each_sample_over_its_own_step():
    # An open-loop torque ignores the state, so it is sampled every step even
    # with ts=None: sample k acts over [k dt, (k+1) dt). A unit impulse in the
    # first sample must reach the hub in the first step, as with ts=dt.
    dt = 1e-3
    values = [1.0] + [0.0] * 20
    sc = fq.Scenario(controller=fq.OpenLoop(torque=values, dt=dt), dt=dt, t_end=0.02, stride=1)
    a = fq.simulate(sc)
    b = fq.simulate(sc, ts=dt)
    assert np.array_equal(a.theta_dot, b.theta_dot)
    assert np.array_equal(a.tau, b.tau)
    assert a.tau[0] == 1.0 and a.tau[1] == 0.0
    assert a.theta_dot[1] > 0.1  # the impulse dt * 1 N m over I ~ 0.006 kg m^2
