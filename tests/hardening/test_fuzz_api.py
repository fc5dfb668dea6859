"""Fuzzing the public API with random, often invalid, parameters.

Every call either succeeds with finite outputs or raises a
:class:`flexquant.errors.FlexquantError` that names the offending parameter;
never a Rust panic (``pyo3_runtime.PanicException``, a ``BaseException``), a
bare ``TypeError``/``ValueError``, a crash or a hang.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import time

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import (
    DivergedError,
    FlexquantError,
    InvalidParameterError,
    OutputTooLargeError,
    UnstableStepError,
)
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

NAN = math.nan
INF = math.inf
SPECIAL = [0.0, -0.0, -1.0, NAN, INF, -INF, 1e300, -1e300, 5e-324, -5e-324]
RESULT_ARRAYS = ("t", "theta", "theta_dot", "tip", "alpha", "energy", "tau", "u_d", "v", "theta_n")
MAX_STEPS = 20_000
T_END_MAX = 0.05


def fuzz(max_examples: int) -> settings:
    return settings(
        max_examples=max_examples,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )


def _check_error(exc: BaseException) -> None:
    """The error contract: a FlexquantError whose message names the parameter."""
    if not isinstance(exc, FlexquantError):
        raise AssertionError(
            f"expected a FlexquantError, got {type(exc).__module__}.{type(exc).__name__}: {exc}"
        ) from exc
    msg = str(exc)
    assert msg, f"{type(exc).__name__} with an empty message"
    if isinstance(exc, InvalidParameterError):
        name = getattr(exc, "name", None)
        assert isinstance(name, str) and name, f"InvalidParameterError without .name: {msg}"
        assert name in msg, f".name {name!r} not in message {msg!r}"
    if isinstance(exc, InvalidParameterError | UnstableStepError | OutputTooLargeError):
        assert isinstance(exc, ValueError), f"{type(exc).__name__} is not a ValueError"
    if isinstance(exc, UnstableStepError):
        assert "dt" in msg, msg
    if isinstance(exc, DivergedError):
        assert isinstance(exc, ArithmeticError)


def _call(fn, *args, **kwargs):
    """Runs fn; returns (result, None) or (None, exc) after checking the error contract."""
    try:
        return fn(*args, **kwargs), None
    except BaseException as exc:  # noqa: BLE001 - PanicException derives from BaseException
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        _check_error(exc)
        return None, exc


# ---------------------------------------------------------------- strategies


@st.composite
def num(draw, clean: bool, lo: float, hi: float, default: float | None = None):
    """A float in [lo, hi] (clean) or, often, a special / out-of-range value."""
    branches = []
    if default is not None:
        branches.append(st.just(default))
    branches.append(st.floats(lo, hi, allow_nan=False, allow_infinity=False))
    if not clean:
        branches.append(st.sampled_from(SPECIAL))
        branches.append(st.floats(allow_nan=True, allow_infinity=True))
    return draw(st.one_of(branches))


@st.composite
def plants(draw, clean: bool):
    d = fq.PlantParams()
    return fq.PlantParams(
        L=draw(num(clean, 0.2, 0.8, d.L)),
        EI=draw(num(clean, 0.05, 0.5, d.EI)),
        T=draw(num(clean, 0.0, 0.1, d.T)),
        I=draw(num(clean, 0.001, 0.01, d.I)),
        c=draw(num(clean, 0.0, 0.1, d.c)),
        rho=draw(num(clean, 0.05, 0.3, d.rho)),
    )


def gains(draw, clean: bool, n: int, lo: float = 0.0, hi: float = 50.0) -> list[float]:
    return [draw(num(clean, lo, hi)) for _ in range(n)]


@st.composite
def controllers(draw, clean: bool):
    kind = draw(st.sampled_from(["none", "pid", "proposed", "adaptive", "open_const", "open_ser"]))
    if kind == "none":
        return fq.NoControl()
    if kind == "pid":
        return fq.PIDController(*gains(draw, clean, 3))
    if kind == "adaptive":
        return fq.AdaptiveController(*gains(draw, clean, 10, 0.0, 5.0))
    if kind == "proposed":
        k, k_theta, beta, k1 = gains(draw, clean, 4, 0.0, 50.0)
        o2, w = gains(draw, clean, 2, 1e-3, 1.0)
        mu = tuple(gains(draw, clean, 8, 0.0, 1.0))
        e1, i0, r0, t0 = gains(draw, clean, 4, 0.0, 1.0)
        return fq.ProposedController(k, k_theta, beta, k1, o2, w, mu, e1, i0, r0, t0)
    if kind == "open_const":
        return fq.OpenLoop(torque=draw(num(clean, -1.0, 1.0)))
    series = draw(st.lists(num(clean, -1.0, 1.0), min_size=0, max_size=8))
    return fq.OpenLoop(torque=series, dt=draw(num(clean, 1e-3, 0.05)))


@st.composite
def quantizers(draw, clean: bool):
    kind = draw(st.sampled_from(["none", "hyst", "log", "uniform"]))
    if kind == "none":
        return None
    if kind == "uniform":
        return fq.UniformQuantizer(step=draw(num(clean, 1e-4, 0.5)))
    cls = fq.HysteresisQuantizer if kind == "hyst" else fq.LogarithmicQuantizer
    return cls(u_min=draw(num(clean, 1e-4, 0.5)), eps=draw(num(clean, 0.05, 0.95)))


@st.composite
def dead_zones(draw, clean: bool):
    if draw(st.booleans()):
        return None
    return fq.DeadZone(
        g=draw(num(clean, 0.1, 2.0)),
        l1=draw(num(clean, 0.0 if not clean else 0.01, 0.5)),
        l2=draw(num(clean, -0.5, -0.01)),
        one_sided=draw(st.booleans()),
    )


@st.composite
def disturbances(draw, clean: bool):
    if draw(st.booleans()):
        return fq.NoDisturbance()
    return fq.SineDisturbance(
        offset=draw(num(clean, -1.0, 1.0)),
        amplitudes=tuple(draw(st.lists(num(clean, -2.0, 2.0), max_size=4))),
        omega=draw(num(clean, 0.0, 10.0)),
        scale=draw(num(clean, 0.0, 0.1)),
    )


BAD_N_NODES = [0, 3, -1, 1, 10**7, 10**6 + 1, 5.5, True, False, NAN, "8", None]


@st.composite
def sim_kwargs(draw):
    clean = draw(st.booleans())
    kw: dict = {}
    kw["plant"] = draw(plants(clean))
    if clean:
        kw["n_nodes"] = draw(st.integers(4, 40))
    else:
        kw["n_nodes"] = draw(st.one_of(st.integers(4, 40), st.sampled_from(BAD_N_NODES)))
    dt = draw(num(clean, 1e-5, 1e-3, 1e-4))
    t_end = draw(num(clean, 0.0, T_END_MAX, 0.01))
    # Keep horizons short: with a valid-looking step and horizon, at most MAX_STEPS steps.
    if isinstance(dt, float) and math.isfinite(dt) and dt > 0:
        if isinstance(t_end, float) and math.isfinite(t_end) and t_end > 0:
            t_end = min(t_end, T_END_MAX, MAX_STEPS * dt)
    kw["dt"] = dt
    kw["t_end"] = t_end
    if clean:
        kw["stride"] = draw(st.integers(1, 50))
        kw["scheme"] = "implicit"
    else:
        kw["stride"] = draw(
            st.one_of(st.integers(1, 50), st.sampled_from([0, -1, -(2**40), 2**40]))
        )
        kw["scheme"] = draw(st.sampled_from(["implicit", "explicit", "bogus"]))
    kw["controller"] = draw(controllers(clean))
    kw["quantizer"] = draw(quantizers(clean))
    kw["dead_zone"] = draw(dead_zones(clean))
    kw["disturbance"] = draw(disturbances(clean))
    kw["theta_d"] = draw(num(clean, -1.0, 1.0, 0.0))
    ts_kind = draw(st.sampled_from(["none", "multiple", "random"]))
    if ts_kind == "multiple" and isinstance(dt, float):
        kw["ts"] = dt * draw(st.integers(1, 10))
    elif ts_kind == "random":
        kw["ts"] = draw(num(clean, 1e-5, 1e-2))
    else:
        kw["ts"] = None
    kw["store_profile"] = draw(st.booleans())
    return kw


# ----------------------------------------------------------------- simulate


@pytest.mark.slow
@fuzz(600)
@given(kw=sim_kwargs())
@example(kw={"n_nodes": 10**7, "t_end": 0.01})
@example(kw={"n_nodes": 5.5, "t_end": 0.01})
@example(kw={"n_nodes": True, "t_end": 0.01})
@example(kw={"dt": NAN, "t_end": 0.01})
@example(kw={"dt": INF, "t_end": 0.01})
@example(kw={"dt": 1e300, "t_end": 0.01})
@example(kw={"dt": -1e-4, "t_end": 0.01})
@example(kw={"t_end": -1.0})
@example(kw={"t_end": NAN})
@example(kw={"t_end": INF})
@example(kw={"t_end": 0.01, "stride": 2**40})
@example(kw={"t_end": 0.01, "scheme": "explicit", "dt": 1e-3})
@example(kw={"t_end": 0.01, "ts": 1.5e-4})
@example(kw={"t_end": 0.01, "controller": fq.OpenLoop(torque=[0.1], dt=1e-3)})
@example(kw={"t_end": 0.01, "controller": fq.OpenLoop(torque=[], dt=1e-3)})
def test_simulate_finite_or_named_error(kw):
    res, exc = _call(fq.simulate, **kw)
    if exc is not None:
        return
    for name in RESULT_ARRAYS:
        arr = np.asarray(getattr(res, name))
        assert np.all(np.isfinite(arr)), f"non-finite `{name}` in a successful run: {kw}"
    assert res.t.size >= 1
    assert res.theta.shape == res.t.shape


def test_simulate_absurd_step_count_is_refused_quickly():
    """t_end / dt ~ 1e298 steps must be refused (not run) within seconds."""
    code = textwrap.dedent(
        """
        import flexquant as fq
        for kw in (dict(dt=5e-324, t_end=0.05, stride=2**40, store_profile=False),
                   dict(dt=1e-300, t_end=0.05),
                   dict(dt=1e-4, t_end=1e300, stride=2**40, store_profile=False)):
            try:
                fq.simulate(n_nodes=8, **kw)
            except fq.errors.FlexquantError as e:
                print(type(e).__name__, getattr(e, "name", ""), e)
            else:
                print("OK")
        """
    )
    t0 = time.monotonic()
    try:
        out = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=30
        )
    except subprocess.TimeoutExpired:
        pytest.fail("simulate with ~1e298 steps hung instead of being refused")
    assert out.returncode == 0, out.stderr[-2000:]
    assert time.monotonic() - t0 < 30
    assert "OK" not in out.stdout.split(), out.stdout


def test_tiny_dt_is_named_dt():
    # The trapezoidal rule's step matrix K + (4/dt^2) M overflows there.
    with pytest.raises(InvalidParameterError) as info:
        fq.simulate(n_nodes=8, dt=1e-160, t_end=0.0, scheme="implicit")
    assert info.value.name == "dt", info.value.name
    # The exact step (the default) is e^(A dt), close to the identity: it runs, and the
    # shape has not moved.
    res = fq.simulate(n_nodes=8, dt=1e-160, t_end=1e-158, stride=1)
    assert res.n_steps == 100 and np.isfinite(res.theta).all()
    assert res.tip[-1] == res.tip[0]


# ------------------------------------------------------------ actuator parts

arrays_1d = st.lists(
    st.one_of(
        st.floats(-10.0, 10.0),
        st.sampled_from([0.0, -0.0, NAN, INF, -INF, 1e300, -1e300, 5e-324]),
    ),
    max_size=40,
).map(lambda v: np.asarray(v, dtype=float))


@fuzz(300)
@given(q=quantizers(clean=False), u=arrays_1d)
def test_quantizer_apply(q, u):
    if q is None:
        q = fq.HysteresisQuantizer()
    out, exc = _call(q.apply, u)
    if exc is not None:
        return
    out = np.asarray(out)
    assert out.shape == u.shape
    fin = np.isfinite(u)
    if fin.all():
        assert np.all(np.isfinite(out)), (q, u, out)


@fuzz(300)
@given(dz=dead_zones(clean=False), v=arrays_1d)
def test_dead_zone_apply(dz, v):
    if dz is None:
        dz = fq.DeadZone()
    out, exc = _call(dz.apply, v)
    if exc is not None:
        return
    out = np.asarray(out)
    assert out.shape == v.shape
    # Finite where the input is finite and g (|v| + |l1| + |l2|) does not overflow.
    with np.errstate(all="ignore"):
        bound = abs(dz.g) * (np.abs(v) + abs(dz.l1) + abs(dz.l2))
    fin = np.isfinite(v) & np.isfinite(bound)
    assert np.all(np.isfinite(out[fin])), (dz, v, out)


@fuzz(60)
@given(
    arr=st.one_of(
        st.just(np.zeros((2, 2))),
        st.just([[1.0], [2.0]]),
        st.just(np.zeros(0)),
    ),
    which=st.sampled_from(["q", "dz"]),
)
def test_apply_rejects_non_1d(arr, which):
    obj = fq.HysteresisQuantizer() if which == "q" else fq.DeadZone()
    out, exc = _call(obj.apply, arr)
    if exc is None:
        assert np.asarray(arr).ndim == 1


@pytest.mark.parametrize("which", ["q", "dz"])
def test_apply_rejects_scalar(which):
    obj = fq.HysteresisQuantizer() if which == "q" else fq.DeadZone()
    with pytest.raises(InvalidParameterError):
        obj.apply(np.float64(0.5))


# ------------------------------------------------------- natural frequencies


@fuzz(150)
@given(
    clean=st.booleans(),
    data=st.data(),
    n_nodes=st.one_of(
        st.integers(4, 300),
        st.sampled_from([0, 1, 3, 10**7, 2**40, 2**63, True, False]),
    ),
    count=st.one_of(st.integers(0, 12), st.sampled_from([0, 10**6, 2**40, 2**63, True])),
    clamped=st.booleans(),
)
def test_natural_frequencies(clean, data, n_nodes, count, clamped):
    plant = data.draw(plants(clean))
    t0 = time.monotonic()
    out, exc = _call(fq.natural_frequencies, plant, n_nodes, count, clamped)
    assert time.monotonic() - t0 < 5.0, f"natural_frequencies({n_nodes=}, {count=}) too slow"
    if exc is not None:
        return
    out = np.asarray(out)
    assert out.ndim == 1
    assert out.size <= max(int(count), 0)
    assert np.all(np.isfinite(out))
    assert np.all(out >= 0)
    assert np.all(np.diff(out) >= 0)


@pytest.mark.parametrize(("n_nodes", "count"), [(8, -1), (-1, 3), (2**64, 3), (8, 2**64), (NAN, 3)])
def test_natural_frequencies_out_of_range_ints(n_nodes, count):
    with pytest.raises(FlexquantError):
        fq.natural_frequencies(fq.PlantParams(), n_nodes, count)


# ------------------------------------------------------------------- sweep

SWEEP_BASE = fq.Scenario(n_nodes=8, dt=1e-3, t_end=0.01, stride=5, controller=fq.PIDController())
PATHS = [
    "controller.kp",
    "controller.kd",
    "plant.EI",
    "plant.L",
    "theta_d",
    "dt",
    "controller.nope",
    "nope",
    "plant.nope.deeper",
    "quantizer.eps",
    "controller.mu.3",
    ".",
    "plant.",
]
NUMS = st.one_of(
    st.floats(-5.0, 5.0), st.sampled_from([NAN, INF, -INF, 0.0, True, "1", None, [1.0]])
)
SPECS = st.one_of(
    st.tuples(st.sampled_from(["uniform", "normal", "loguniform"]), NUMS, NUMS),
    st.tuples(st.sampled_from(["uniform", "normal", "loguniform", "gamma", "", None]), NUMS),
    st.tuples(st.sampled_from(["uniform", "normal", "bogus"]), NUMS, NUMS, NUMS),
    st.tuples(st.just("choice"), st.lists(NUMS, max_size=3)),
    st.tuples(st.just("choice"), st.sampled_from(["abc", 3, None])),
    st.just(()),
    st.just(("choice",)),
    st.lists(st.floats(0.1, 5.0), max_size=2),
    st.sampled_from([None, 1.0, "uniform", {"kind": "bogus"}, {"kind": "uniform"}]),
)


@fuzz(150)
@given(space=st.dictionaries(st.sampled_from(PATHS), SPECS, min_size=1, max_size=3))
@example(space={"controller.kp": ("uniform", 2.0, 1.0)})
@example(space={"controller.kp": ("gamma", 1.0, 2.0)})
@example(space={"controller.kp": ("uniform", 1.0)})
@example(space={"nope.kp": ("uniform", 1.0, 2.0)})
@example(space={"controller.kp": ("uniform", "a", 2.0)})
def test_sweep_space_validation(space):
    sw = fq.sweeps

    # The space must be validated before anything runs.
    calls = []
    orig = sw.execute.run_batch

    def spy(*a, **k):
        calls.append(1)
        return orig(*a, **k)

    sw.execute.run_batch = spy
    try:
        df, exc = _call(fq.sweep, SWEEP_BASE, space, n=2, progress=False)
    finally:
        sw.execute.run_batch = orig
    if exc is not None:
        assert isinstance(exc, InvalidParameterError), f"{type(exc).__name__}: {exc}"
        assert not calls, "the sweep ran samples before rejecting the space"
        assert exc.name in space or exc.name == "space" or exc.name == "n", (exc.name, space)
        return
    assert len(df) >= 2
    assert set(df["status"]) <= set(sw.STATUSES)
    for path in space:
        assert path in df.columns


def test_sweep_empty_path_is_named():
    with pytest.raises(InvalidParameterError) as info:
        fq.sweep(SWEEP_BASE, {"": ("uniform", 1.0, 2.0)}, n=2, progress=False)
    assert info.value.name
