"""Input validation of the plant simulation, output shapes and disturbance input paths."""

from __future__ import annotations

import math
import time

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError

SHORT = {"t_end": 0.01, "dt": 1e-3, "n_nodes": 16}


def raises_named(name: str, **changes):
    """Runs a short scenario with ``changes`` and checks the error names ``name``."""
    kw = {**SHORT, **changes}
    with pytest.raises(InvalidParameterError) as info:
        fq.simulate(**kw)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.name == name, (e.name, str(e))
    assert name in str(e), str(e)
    return e


# ------------------------------------------------------------------ plant

PLANT_BAD = (
    [(f, v) for f in ("L", "EI", "rho", "I") for v in (0.0, -1.0)]
    + [("c", -0.1), ("T", -0.1)]
    + [(f, v) for f in ("L", "EI", "T", "I", "c", "rho") for v in (math.nan, math.inf, -math.inf)]
)


@pytest.mark.parametrize(("field", "value"), PLANT_BAD)
def test_bad_plant_parameter_is_named(field, value):
    raises_named(f"plant.{field}", plant=fq.PlantParams(**{field: value}))


# ------------------------------------------------------------- run settings

RUN_BAD = [
    ("n_nodes", {"n_nodes": 3}),
    ("n_nodes", {"n_nodes": 0}),
    ("dt", {"dt": 0.0}),
    ("dt", {"dt": -1e-3}),
    ("dt", {"dt": math.nan}),
    ("dt", {"dt": math.inf}),
    ("t_end", {"t_end": -1.0}),
    ("t_end", {"t_end": math.nan}),
    ("t_end", {"t_end": math.inf}),
    ("theta_d", {"theta_d": math.nan}),
    ("theta_d", {"theta_d": math.inf}),
    ("initial.theta", {"initial": fq.InitialState(theta=math.nan)}),
    ("initial.theta", {"initial": fq.InitialState(theta=-math.inf)}),
    ("initial.theta_dot", {"initial": fq.InitialState(theta_dot=math.nan)}),
    ("stride", {"stride": 0}),
]


@pytest.mark.parametrize(
    ("name", "changes"), RUN_BAD, ids=[f"{n}-{i}" for i, (n, _) in enumerate(RUN_BAD)]
)
def test_bad_run_setting_is_named(name, changes):
    raises_named(name, **changes)


# ----------------------------------------------------- inputs that must cover the run


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        (
            "disturbance.series",
            {"disturbance": fq.SeparableDisturbance(profile=1.0, series=[1.0] * 10, dt=1e-3)},
        ),
        (
            "disturbance.values",
            {"disturbance": fq.FieldDisturbance(values=np.ones((10, 17)), dt=1e-3)},
        ),
        # Zero-order hold: 9 samples hold the torque over [0, 9e-3) only.
        ("controller.torque", {"controller": fq.OpenLoop([0.1] * 9, dt=1e-3)}),
    ],
    ids=["separable", "field", "open_loop"],
)
def test_series_too_short_for_horizon(name, changes):
    # 10 samples every 1e-3 s span 9e-3 s < t_end = 1e-2 s.
    e = raises_named(name, **changes)
    assert "cover" in str(e)


def test_series_exactly_covering_horizon_is_accepted():
    # 11 interpolated samples every 1e-3 s span exactly t_end = 1e-2 s; 10 held torque
    # samples cover the 10 steps [k dt, (k+1) dt).
    res = fq.simulate(
        **SHORT,
        disturbance=fq.SeparableDisturbance(1.0, [1.0] * 11, 1e-3),
        controller=fq.OpenLoop([0.1] * 10, dt=1e-3),
    )
    assert res.t[-1] == pytest.approx(0.01)


# ---------------------------------------------------- nodal arrays of the wrong length

N = SHORT["n_nodes"]
Z_WRONG = np.linspace(0.0, 0.419, N)  # N values instead of N + 1


@pytest.mark.parametrize(
    ("name", "changes"),
    [
        (
            "disturbance.profile",
            {
                "disturbance": fq.SeparableDisturbance(
                    profile=np.ones(N), series=[1.0, 1.0], dt=0.01
                )
            },
        ),
        (
            "disturbance.profile",
            {
                "disturbance": fq.SeparableDisturbance(
                    profile=lambda z: z[1:], series=[1.0, 1.0], dt=0.01
                )
            },
        ),
        (
            "disturbance.values.1",  # the first short row
            {"disturbance": fq.FieldDisturbance(values=np.ones((11, N)), dt=1e-3)},
        ),
        (
            "initial.alpha",
            {"initial": fq.InitialState(alpha_nodes=lambda z: 0.5 * z[1:] ** 2)},
        ),
        ("initial.alpha_dot", {"initial": fq.InitialState(alpha_dot_nodes=lambda z: z[:-1])}),
        ("initial.alpha", {"initial": fq.InitialState(alpha_nodes=0.5 * Z_WRONG**2)}),
        (
            "initial.alpha",
            {"initial": fq.InitialState(alpha_nodes=0.5 * np.linspace(0.0, 0.419, N + 2) ** 2)},
        ),
    ],
    ids=[
        "profile_array",
        "profile_callable",
        "field_rows",
        "alpha_callable",
        "alpha_dot_callable",
        "alpha_array_N",
        "alpha_array_N+2",
    ],
)
def test_nodal_array_of_wrong_length(name, changes):
    raises_named(name, **changes)


@pytest.mark.parametrize("key", ["alpha", "alpha_dot"])
def test_core_refuses_wrong_length_initial_state(key):
    nodal = fq.NodalState(alpha=lambda z: 0.5 * z**2, alpha_dot=lambda z: 0.0 * z)
    cfg = fq.Scenario(**SHORT, initial=nodal).to_core()
    cfg["initial"][key] = cfg["initial"][key][:-1]
    with pytest.raises(InvalidParameterError) as info:
        fq._core.simulate(cfg)
    assert info.value.name == f"initial.{key}" and f"initial.{key}" in str(info.value)


# ------------------------------------------------------------------ output shapes


def test_zero_horizon_records_one_instant():
    res = fq.simulate(n_nodes=16, dt=1e-3, t_end=0.0)
    assert res.n_steps == 0
    np.testing.assert_array_equal(res.t, [0.0])
    assert res.alpha.shape == (1, 17)
    # The one record is the initial state (paper shape 0.5 z^2, theta = 0).
    np.testing.assert_allclose(res.alpha[0], 0.5 * res.z**2, rtol=1e-15)
    assert res.theta[0] == 0.0 and res.tip[0] == res.alpha[0, -1]


@pytest.mark.parametrize("n", [8, 37])
def test_output_shapes(n):
    L = 0.5
    res = fq.simulate(plant=fq.PlantParams(L=L), n_nodes=n, dt=1e-3, t_end=0.0505, stride=7)
    n_t = res.t.size
    assert res.alpha.shape == (n_t, n + 1)
    assert res.z.shape == (n + 1,) and res.z[0] == 0.0 and res.z[-1] == L
    assert res.t[-1] == res.n_steps * 1e-3
    assert res.n_steps == 51  # ceil(0.0505 / 1e-3)
    for name in ("theta", "theta_dot", "tip", "energy", "tau"):
        assert getattr(res, name).shape == (n_t,), name
    np.testing.assert_array_equal(res.alpha[:, 0], 0.0)  # clamp at the hub
    np.testing.assert_array_equal(res.alpha[:, -1], res.tip)


@pytest.mark.parametrize(
    ("t_end", "dt", "stride", "n_steps"),
    [
        (0.01, 1e-3, 1, 10),
        (0.01, 1e-3, 5, 10),
        (0.0123, 1e-3, 5, 13),
        (0.01, 1e-3, 20, 10),
        (0.3, 0.1, 2, 3),
        (0.7, 0.1, 7, 7),
    ],
)
def test_stride_decimation(t_end, dt, stride, n_steps):
    res = fq.simulate(n_nodes=8, dt=dt, t_end=t_end, stride=stride)
    assert res.n_steps == n_steps  # ceil(t_end/dt), tolerant to the rounding of t_end/dt
    steps = list(range(0, n_steps + 1, stride))
    if steps[-1] != n_steps:
        steps.append(n_steps)  # the last step is always recorded
    np.testing.assert_array_equal(res.t, np.array(steps) * dt)
    assert res.alpha.shape == (len(steps), 9)


# ------------------------------------------------------------ disturbance input paths


@pytest.mark.parametrize("scheme", ["implicit", "explicit"])
def test_field_equals_separable(scheme):
    n, t_end, sdt = 16, 0.5, 2e-3
    plant = fq.PlantParams()
    disc = fq.Scenario().discretization
    dt = 1e-4
    if scheme == "explicit":  # a step below half the stability limit that divides t_end
        dt = t_end / np.ceil(t_end / (0.5 * fq.explicit_dt_max(plant, n, discretization=disc)))
    z = np.linspace(0.0, plant.L, n + 1)
    profile = z * (1.0 + np.cos(3.0 * z))
    series = np.sin(7.0 * np.arange(int(round(t_end / sdt)) + 1) * sdt) + 0.3
    common = dict(
        plant=plant,
        n_nodes=n,
        dt=dt,
        t_end=t_end,
        scheme=scheme,
        stride=10,
        controller=fq.OpenLoop(0.02),
        store_profile=True,
    )
    a = fq.simulate(**common, disturbance=fq.SeparableDisturbance(profile, series, sdt))
    b = fq.simulate(**common, disturbance=fq.FieldDisturbance(np.outer(series, profile), sdt))
    # Same linear interpolation in time, re-associated: only round-off (~1e-16) differs.
    for name in ("theta", "tip", "alpha"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-12 * np.max(np.abs(x)), err_msg=name)


def test_field_equals_paper_sine_disturbance():
    n, dt, t_end = 16, 1e-4, 0.5
    z = np.linspace(0.0, fq.PlantParams().L, n + 1)
    t = np.arange(int(round(t_end / dt)) + 1) * dt
    zt = np.pi * np.outer(t, z)
    f = (0.6 + np.sin(zt) + np.sin(2 * zt) + np.sin(3 * zt)) * z / 100.0  # paper F(z, t)
    common = dict(n_nodes=n, dt=dt, t_end=t_end, stride=10, controller=fq.NoControl())
    a = fq.simulate(**common, disturbance=fq.SineDisturbance())
    b = fq.simulate(**common, disturbance=fq.FieldDisturbance(f, dt))
    # Tabulated at the plant steps, the field is the formula itself; the core's sine recurrence
    # is accurate to ~1e-12 of F, so trajectories agree to ~1e-10 of their size.
    for name in ("theta", "tip", "alpha"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(y, x, rtol=0, atol=1e-10 * np.max(np.abs(x)), err_msg=name)


def test_output_that_would_not_fit_is_refused_up_front():
    with pytest.raises(fq.errors.OutputTooLargeError) as e:
        fq.simulate(n_nodes=20_000, dt=1e-4, t_end=100.0, stride=1, disturbance=fq.NoDisturbance())
    assert e.value.bytes_needed > e.value.bytes_limit
    assert str(e.value.bytes_needed) in str(e.value)


def test_explicit_scheme_on_a_huge_grid_checks_its_limit_quickly():
    # The stability limit comes from Lanczos on the banded operators (a dense
    # eigen-solve would take hours at this size): a step above it is refused
    # as unstable, one below it is accepted, both within a few seconds.
    n = 50_000
    dt_max = fq.explicit_dt_max(n_nodes=n)
    t0 = time.perf_counter()
    with pytest.raises(fq.errors.UnstableStepError) as e:
        fq.simulate(n_nodes=n, scheme="explicit", dt=1.01 * dt_max, t_end=0.0)
    assert e.value.dt_max == dt_max
    res = fq.simulate(n_nodes=n, scheme="explicit", dt=0.99 * dt_max, t_end=0.0)
    assert res.t.size == 1
    assert time.perf_counter() - t0 < 5.0


def test_a_diverging_loop_stops_quickly_with_the_time():
    # Sampled every step at 2 kHz the proposed law's boundary layer makes the
    # loop unstable (closed implicitly, ts = None, it is not).
    sc = fq.scenarios.paper("proposed").replace(dt=5e-4, ts=5e-4, quantizer=None, dead_zone=None)
    with pytest.raises(fq.errors.DivergedError) as e:
        fq.simulate(sc)
    assert 0.0 < e.value.t < 0.1
    assert f"{e.value.t:.6f}" in str(e.value)
    part = e.value.partial
    assert not part.success and part.t[-1] <= e.value.t
    assert np.all(np.isfinite(part.theta))


@pytest.mark.parametrize("L", [1e200, 1e-300, 2e3, 1e-4])
def test_link_length_out_of_range_is_named_plant_L_not_the_initial_shape(L):
    # The paper's initial shape 0.5 z^2 overflows at L = 1e200; it used to be
    # reported as `initial.alpha[1]`.
    e = raises_named("plant.L", plant=fq.PlantParams(L=L))
    assert "[0.001, 1000] m" in str(e)
    assert len(str(e)) < 160, str(e)


def test_step_limit_message_prints_dt_compactly():
    e = raises_named("t_end", dt=1e-300, t_end=1.0)
    assert "dt = 1e-300 s" in str(e), str(e)
    assert len(str(e)) < 160, str(e)
