"""Property tests of the quantizers of the control channel (docs/user_guide/model.md, section 2).

Every test states its property in its name. The hysteresis quantizer is
checked against facts computed independently here (the level set, the
threshold table, the literal case table of eq. (5)), never against its own
implementation. Inputs are random walks, steps (with held values) and
sinusoids with random amplitude and offset, scaled by u_min, for random
u_min in [1e-3, 10] and eps in (0.05, 0.95).
"""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError
from hypothesis import assume, given, note
from hypothesis import strategies as st

# Tolerance when matching an output to a level. The package computes
# u_i = u_min * eps**(1-i) (and u_i*(1+delta)) with its own operations, this
# file with Python's; each path rounds a few times, so the two agree to a few
# ulps (~1e-15 relative). Adjacent levels differ by at least a factor
# min(1 + delta, (1+eps)/(2 eps)) >= 1.026 for eps < 0.95, so 1e-12 accepts
# rounding and can never confuse two levels.
REL = 1e-12
# eq. (5) leaves the equality cases at its thresholds open (and the two
# implementations may round a threshold to neighbouring floats), so the
# comparisons with the literal eq. (5) skip inputs within GAP (relative) of
# any threshold.
GAP = 1e-9

u_mins = st.floats(-3.0, 1.0).map(lambda x: 10.0**x)  # log-uniform in [1e-3, 10]
epss = st.floats(0.05, 0.95, exclude_min=True, exclude_max=True)


def _delta(eps: float) -> float:
    return (1.0 - eps) / (1.0 + eps)


def _levels(u_min: float, eps: float, top: float) -> np.ndarray:
    """u_i = eps^(1-i) u_min for i = 1..K, with u_K well above ``top``."""
    k = max(3, math.ceil(math.log(max(top, u_min) / u_min) / math.log(1.0 / eps)) + 3)
    i = np.arange(1, k + 1)
    return u_min * eps ** (1.0 - i)


def _level_set(u_min: float, eps: float, top: float) -> np.ndarray:
    """All positive output magnitudes {u_i} U {u_i (1+delta)} up to above ``top``."""
    u = _levels(u_min, eps, top)
    return np.sort(np.concatenate([u, u * (1.0 + _delta(eps))]))


def _thresholds(u_min: float, eps: float, top: float) -> np.ndarray:
    """Every switching threshold of the table in docs/user_guide/model.md, section 2:
    u_min/(1+delta) (u_1 -> 0), u_i (0 -> u_1 and u_i(1+delta) <-> u_i /
    u_{i-1}(1+delta) -> u_i) and u_i/(1-delta) (u_i -> u_i(1+delta) and
    u_{i+1} -> u_i(1+delta), since u_{i+1}/(1+delta) = u_i/(1-delta))."""
    d = _delta(eps)
    u = _levels(u_min, eps, top)
    return np.sort(np.concatenate([[u_min / (1.0 + d)], u, u / (1.0 - d)]))


def _in_level_set(y: np.ndarray, u_min: float, eps: float) -> np.ndarray:
    a = np.abs(y)
    lev = _level_set(u_min, eps, float(a.max(initial=u_min)))
    rel = np.min(np.abs(a[:, None] - lev[None, :]), axis=1) / np.where(a > 0.0, a, 1.0)
    return (y == 0.0) | (rel <= REL)


def _away_from_thresholds(a: np.ndarray, u_min: float, eps: float) -> np.ndarray:
    thr = _thresholds(u_min, eps, float(np.max(a, initial=u_min)))
    rel = np.min(np.abs(a[:, None] - thr[None, :]) / thr[None, :], axis=1)
    return rel > GAP


def eq5_rising(a: np.ndarray, u_min: float, eps: float) -> np.ndarray:
    """Literal eq. (5) for u_dot > 0 (magnitudes), from the paper's case table:
    0 for u_min/(1+delta) <= |u| < u_min (and, below u_min/(1+delta), where
    eq. (5) has no rising case, the initial output 0 is never left);
    u_i for u_i < |u| <= u_i/(1-delta);
    u_i(1+delta) for u_i/(1-delta) < |u| <= u_i(1+delta)/(1-delta).
    NaN where no case applies (only at equality cases)."""
    d = _delta(eps)
    out = np.full(a.shape, np.nan)
    out[a < u_min] = 0.0
    for ui in _levels(u_min, eps, float(np.max(a, initial=u_min))):
        out[(ui < a) & (a <= ui / (1.0 - d))] = ui
        out[(ui / (1.0 - d) < a) & (a <= ui * (1.0 + d) / (1.0 - d))] = ui * (1.0 + d)
    return out


def eq5_falling(a: np.ndarray, u_min: float, eps: float) -> np.ndarray:
    """Literal eq. (5) for u_dot < 0 (magnitudes), from the paper's case table:
    u_i for u_i/(1+delta) < |u| <= u_i;
    u_i(1+delta) for u_i < |u| <= u_i/(1-delta);
    0 for |u| < u_min/(1+delta)."""
    d = _delta(eps)
    out = np.full(a.shape, np.nan)
    out[a < u_min / (1.0 + d)] = 0.0
    for ui in _levels(u_min, eps, float(np.max(a, initial=u_min))):
        out[(ui / (1.0 + d) < a) & (a <= ui)] = ui
        out[(ui < a) & (a <= ui / (1.0 - d))] = ui * (1.0 + d)
    return out


# ------------------------------------------------------------------ inputs
# All in units of u_min (multiplied by u_min in the tests).


@st.composite
def walks(draw) -> np.ndarray:
    """Random walk on log10|u| over about five decades around u_min, with
    sign flips, held samples, exact zeros and jumps."""
    n = draw(st.integers(1, 200))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = draw(st.floats(-1.5, 3.5))
    step = draw(st.floats(0.01, 0.5))
    sign = 1.0
    out = np.empty(n)
    for k in range(n):
        r = rng.random()
        if r < 0.05:
            x = rng.uniform(-1.5, 3.5)
        elif r < 0.10:
            sign = -sign
        elif r < 0.15:
            if k > 0:
                out[k] = out[k - 1]  # held input
                continue
        elif r < 0.17:
            out[k] = 0.0
            continue
        else:
            x = float(np.clip(x + step * rng.standard_normal(), -1.5, 3.5))
        out[k] = sign * 10.0**x
    return out


@st.composite
def steps(draw) -> np.ndarray:
    """Piecewise-constant input: random levels (either sign, or 0), each held
    for 1 to 6 samples."""
    level = st.one_of(
        st.just(0.0),
        st.tuples(st.sampled_from([-1.0, 1.0]), st.floats(-1.5, 3.5)).map(
            lambda p: p[0] * 10.0 ** p[1]
        ),
    )
    parts = draw(st.lists(st.tuples(level, st.integers(1, 6)), min_size=1, max_size=40))
    return np.concatenate([np.full(m, v) for v, m in parts])


@st.composite
def sines(draw) -> np.ndarray:
    """offset + amp sin(2 pi f k + phi) with random amplitude and offset."""
    n = draw(st.integers(2, 200))
    amp = 10.0 ** draw(st.floats(-1.5, 3.0))
    offset = draw(st.one_of(st.just(0.0), st.floats(-3.0, 3.0).map(lambda x: 10.0**x)))
    offset *= draw(st.sampled_from([-1.0, 1.0]))
    f = draw(st.floats(1e-3, 0.5))
    phi = draw(st.floats(0.0, 2.0 * math.pi))
    return offset + amp * np.sin(2.0 * math.pi * f * np.arange(n) + phi)


inputs = st.one_of(walks(), steps(), sines())


def _hyst(u_min: float, eps: float, u: np.ndarray) -> np.ndarray:
    y = fq.HysteresisQuantizer(u_min, eps).apply(u)
    assert y.shape == u.shape
    return y


# ------------------------------------------------------- hysteresis: invariants


@given(u_mins, epss, inputs)
def test_hysteresis_every_output_is_in_the_level_set(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    bad = ~_in_level_set(y, u_min, eps)
    assert not bad.any(), f"not levels: u = {u[bad][:5]}, Q = {y[bad][:5]}"


@given(u_mins, epss, inputs)
def test_hysteresis_sign_of_output_is_sign_of_input_or_output_is_zero(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    ok = (y == 0.0) | (np.sign(y) == np.sign(u))
    assert ok.all(), f"u = {u[~ok][:5]}, Q = {y[~ok][:5]}"


@given(u_mins, epss, inputs)
def test_hysteresis_sector_bound_holds_whenever_abs_u_at_least_u_min(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    d = _delta(eps)
    m = np.abs(u) >= u_min
    # Slack 1e-12 relative: at |u| = u_i/(1-delta) the bound holds with
    # equality in exact arithmetic, so only rounding may push it over.
    ok = np.abs(y[m] - u[m]) <= d * np.abs(u[m]) * (1.0 + 1e-12)
    assert ok.all(), f"u = {u[m][~ok][:5]}, Q = {y[m][~ok][:5]}, delta = {d}"


@given(u_mins, epss, inputs)
def test_hysteresis_output_magnitude_is_zero_or_u_min_whenever_abs_u_below_u_min(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    a = np.abs(y[np.abs(u) < u_min])
    ok = (a == 0.0) | np.isclose(a, u_min, rtol=REL, atol=0.0)
    assert ok.all(), f"|Q| = {a[~ok][:5]} with u_min = {u_min}"


@given(u_mins, epss, inputs)
def test_hysteresis_held_input_never_changes_output(u_min, eps, x):
    # Also hold every sample once more, so every input has a held repeat.
    u = np.repeat(u_min * x, 2)
    y = _hyst(u_min, eps, u)
    held = np.flatnonzero(u[1:] == u[:-1]) + 1
    assert held.size >= u.size // 2
    changed = held[y[held] != y[held - 1]]
    assert changed.size == 0, f"held u = {u[changed][:5]} changed Q"


@given(u_mins, epss, inputs)
def test_hysteresis_switch_count_is_bounded_by_threshold_crossings(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    prev_u = np.concatenate([[0.0], u[:-1]])  # the run starts from input 0
    prev_y = np.concatenate([[0.0], y[:-1]])  # ... and output 0
    switches = int(np.count_nonzero(y != prev_y))
    # Signed thresholds +-t and 0 (a sign change passes through 0). Count, for
    # each consecutive pair, the thresholds in the closed interval between the
    # two samples, widened by 1e-12 relative so a threshold that the package
    # rounds to a neighbouring float is still counted (over-counting only
    # loosens an upper bound).
    t = _thresholds(u_min, eps, float(np.max(np.abs(u), initial=u_min)))
    signed = np.sort(np.concatenate([-t, [0.0], t]))
    lo = np.minimum(prev_u, u)
    hi = np.maximum(prev_u, u)
    lo = lo - 1e-12 * np.abs(lo)
    hi = hi + 1e-12 * np.abs(hi)
    crossings = np.searchsorted(signed, hi, side="right") - np.searchsorted(signed, lo, side="left")
    note(f"switches = {switches}, crossings = {int(crossings.sum())}")
    assert switches <= int(crossings.sum())
    # The bound holds step by step, too: no switch without a crossing.
    assert np.all(crossings[y != prev_y] >= 1)


# -------------------------------------------- hysteresis: literal eq. (5) cases


@given(
    u_mins,
    epss,
    st.floats(0.0, 3.5),
    st.lists(st.floats(-5.0, 0.0), min_size=1, max_size=80),
)
def test_hysteresis_monotone_rise_equals_literal_eq5_rising_cases(u_min, eps, top, fr):
    peak = u_min * 10.0**top
    a = np.unique(peak * 10.0 ** np.asarray(fr))  # strictly increasing, > 0
    a = a[_away_from_thresholds(a, u_min, eps)]
    assume(a.size > 0)
    want = eq5_rising(a, u_min, eps)
    assert not np.isnan(want).any()  # the case table covers every kept input
    got = _hyst(u_min, eps, a)
    np.testing.assert_allclose(got, want, rtol=REL, atol=0.0)
    # The same for a negative rise (sign carried separately).
    np.testing.assert_allclose(_hyst(u_min, eps, -a), -want, rtol=REL, atol=0.0)


@given(
    u_mins,
    epss,
    st.floats(0.0, 3.5),
    st.lists(st.floats(-4.0, 0.0), min_size=1, max_size=40),
    st.lists(st.floats(-5.0, -1e-6), min_size=1, max_size=80),
)
def test_hysteresis_fall_after_monotone_rise_equals_literal_eq5_falling_cases(
    u_min, eps, top, rise_fr, fall_fr
):
    peak = u_min * 10.0**top
    rise = np.unique(np.concatenate([peak * 10.0 ** np.asarray(rise_fr), [peak]]))
    fall = np.unique(peak * 10.0 ** np.asarray(fall_fr))[::-1]  # strictly decreasing, < peak
    rise = rise[_away_from_thresholds(rise, u_min, eps)]
    fall = fall[_away_from_thresholds(fall, u_min, eps)]
    assume(rise.size > 0 and fall.size > 0 and fall[0] < rise[-1])
    y = _hyst(u_min, eps, np.concatenate([rise, fall]))
    y_peak = eq5_rising(rise[-1:], u_min, eps)[0]
    np.testing.assert_allclose(y[rise.size - 1], y_peak, rtol=REL, atol=0.0)
    lit = eq5_falling(fall, u_min, eps)
    assert not np.isnan(lit).any()
    # Read memorylessly, eq. (5)'s falling cases would step UP on the first
    # falling sample inside the peak's own band (e.g. from u_i, reached rising
    # in (u_i, u_i/(1-delta)], to u_i(1+delta)); a hysteresis never moves up
    # while |u| falls (threshold table: the state leaves only downwards below
    # its down-threshold). So the output is eq. (5)'s falling value wherever
    # that is not above the peak's output, and is held at the peak's output
    # otherwise.
    want = np.minimum(lit, y_peak)
    note(f"peak = {rise[-1]!r}, Q(peak) = {y_peak!r}")
    np.testing.assert_allclose(y[rise.size :], want, rtol=REL, atol=0.0)


# ------------------------------------------- hysteresis: chattering, sign flips


@st.composite
def band_fractions(draw) -> np.ndarray:
    """Positions in [0, 1] across a band: random samples or a sinusoid."""
    rand = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=100).map(np.asarray)

    @st.composite
    def sine(d):
        n = d(st.integers(2, 200))
        c = d(st.floats(0.0, 1.0))
        amp = d(st.floats(0.0, 1.0))
        f = d(st.floats(1e-3, 0.5))
        return np.clip(c + amp * np.sin(2 * math.pi * f * np.arange(n)), 0.0, 1.0)

    return draw(st.one_of(rand, sine()))


@given(u_mins, epss, st.floats(-1.5, 3.0), st.sampled_from([-1.0, 1.0]), band_fractions())
def test_hysteresis_oscillation_inside_one_band_never_switches(u_min, eps, x0, sign, fr):
    d = _delta(eps)
    a0 = np.array([u_min * 10.0**x0])
    assume(_away_from_thresholds(a0, u_min, eps)[0])
    level = eq5_rising(a0, u_min, eps)[0]  # the first sample rises from 0
    # The band of the state, from the threshold table: between its down- and
    # up-threshold.
    if level == 0.0:
        lo, hi = u_min * 1e-3, u_min
    else:
        u = _levels(u_min, eps, level)
        i = int(np.argmin(np.abs(np.log(u / level))))
        if math.isclose(u[i], level, rel_tol=REL):  # state u_i
            lo, hi = u[i] / (1.0 + d), u[i] / (1.0 - d)
        else:  # state u_i (1 + delta): find i with u_i (1+delta) = level
            i = int(np.argmin(np.abs(np.log(u * (1.0 + d) / level))))
            assert math.isclose(u[i] * (1.0 + d), level, rel_tol=REL)
            lo, hi = u[i], u[i + 1]
    lo, hi = lo * (1.0 + GAP), hi * (1.0 - GAP)
    assert lo <= a0[0] <= hi
    osc = lo * (hi / lo) ** fr
    y = _hyst(u_min, eps, sign * np.concatenate([a0, osc]))
    note(f"band ({lo!r}, {hi!r}), Q = {y[:3]}")
    assert np.all(y == y[0])
    np.testing.assert_allclose(abs(y[0]), level, rtol=REL, atol=0.0)


@given(
    u_mins,
    epss,
    st.lists(st.floats(0.0, 3.5), min_size=1, max_size=20),
    st.floats(0.0, 3.5),
)
def test_hysteresis_sign_reversal_passes_through_zero_and_enters_from_below(u_min, eps, prefix, xb):
    # A positive history ending at |u| >= u_min (positive output), then one
    # step to a large negative value.
    pos = u_min * 10.0 ** np.asarray(prefix)
    b = np.array([u_min * 10.0**xb])
    assume(_away_from_thresholds(b, u_min, eps)[0])
    y = _hyst(u_min, eps, np.concatenate([pos, -b]))
    assert y[-2] > 0.0
    fresh = _hyst(u_min, eps, -b)[0]
    assert y[-1] < 0.0
    # Exactly the output of a fresh quantizer fed only the new value ...
    assert y[-1] == fresh
    # ... which is the rising case of eq. (5) at |u| (entered from below).
    np.testing.assert_allclose(y[-1], -eq5_rising(b, u_min, eps)[0], rtol=REL, atol=0.0)


@given(u_mins, epss, inputs)
def test_hysteresis_every_sign_reversal_output_equals_fresh_quantizer_on_new_value(u_min, eps, x):
    u = u_min * x
    y = _hyst(u_min, eps, u)
    prev_y = np.concatenate([[0.0], y[:-1]])
    flips = np.flatnonzero((prev_y != 0.0) & (u != 0.0) & (np.sign(u) != np.sign(prev_y)))
    for k in flips:
        assert y[k] == _hyst(u_min, eps, u[k : k + 1])[0], f"u = {u[k]!r} after Q = {prev_y[k]!r}"
    # u = 0 gives 0.
    assert np.all(y[u == 0.0] == 0.0)


# ------------------------------------------------------------ logarithmic


@given(u_mins, epss, inputs, st.integers(0, 2**32 - 1))
def test_logarithmic_is_memoryless_permuting_input_permutes_output(u_min, eps, x, seed):
    u = u_min * x
    perm = np.random.default_rng(seed).permutation(u.size)
    q = fq.LogarithmicQuantizer(u_min, eps)
    assert np.array_equal(q.apply(u[perm]), q.apply(u)[perm])


@given(u_mins, epss, inputs)
def test_logarithmic_level_set_sector_bound_above_and_zero_below_dead_band(u_min, eps, x):
    u = u_min * x
    y = fq.LogarithmicQuantizer(u_min, eps).apply(u)
    d = _delta(eps)
    a = np.abs(y)
    lev = _levels(u_min, eps, float(a.max(initial=u_min)))
    rel = np.min(np.abs(a[:, None] - lev[None, :]), axis=1) / np.where(a > 0.0, a, 1.0)
    ok = (y == 0.0) | ((rel <= REL) & (np.sign(y) == np.sign(u)))
    assert ok.all(), f"u = {u[~ok][:5]}, Q = {y[~ok][:5]}"
    above = np.abs(u) > u_min / (1.0 + d)
    err = np.abs(y[above] - u[above])
    assert np.all(err <= d * np.abs(u[above]) * (1.0 + 1e-12))
    assert np.all(y[above] != 0.0)
    assert np.all(y[np.abs(u) < u_min / (1.0 + d)] == 0.0)


# ---------------------------------------------------------------- uniform

steps_q = st.floats(-4.0, 2.0).map(lambda x: 10.0**x)
unit_values = st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=200).map(np.asarray)


@given(steps_q, unit_values)
def test_uniform_error_at_most_half_step(step, x):
    u = step * x
    y = fq.UniformQuantizer(step).apply(u)
    # Rounding of u/step and of step*k: a few ulps of |u|.
    assert np.all(np.abs(y - u) <= 0.5 * step * (1.0 + 1e-12) + 4e-16 * np.abs(u))


@given(steps_q, unit_values)
def test_uniform_outputs_are_integer_multiples_of_step(step, x):
    k = fq.UniformQuantizer(step).apply(step * x) / step
    assert np.all(np.abs(k - np.round(k)) <= 1e-12 * np.maximum(1.0, np.abs(k)))


@given(steps_q, unit_values)
def test_uniform_is_odd_symmetric(step, x):
    q = fq.UniformQuantizer(step)
    u = step * x
    assert np.array_equal(q.apply(-u), -q.apply(u))


@given(steps_q, unit_values)
def test_uniform_is_monotone_non_decreasing(step, x):
    y = fq.UniformQuantizer(step).apply(np.sort(step * x))
    assert np.all(np.diff(y) >= 0.0)


# -------------------------------------------------------- bad parameters

BAD_U_MIN = [0.0, -1.0, math.nan, math.inf]
BAD_EPS = [0.0, -0.5, 1.0, 1.5, math.nan]


@pytest.mark.parametrize("cls", [fq.HysteresisQuantizer, fq.LogarithmicQuantizer])
@pytest.mark.parametrize("u_min", BAD_U_MIN)
def test_bad_u_min_raises_invalid_parameter_naming_u_min(cls, u_min):
    with pytest.raises(InvalidParameterError) as ei:
        cls(u_min, 0.5).apply([0.1])
    assert ei.value.name == "quantizer.u_min"
    assert isinstance(ei.value, ValueError)


@pytest.mark.parametrize("cls", [fq.HysteresisQuantizer, fq.LogarithmicQuantizer])
@pytest.mark.parametrize("eps", BAD_EPS)
def test_bad_eps_raises_invalid_parameter_naming_eps(cls, eps):
    with pytest.raises(InvalidParameterError) as ei:
        cls(0.02, eps).apply([0.1])
    assert ei.value.name == "quantizer.eps"


@pytest.mark.parametrize("step", [0.0, -0.1, math.nan, math.inf])
def test_bad_step_raises_invalid_parameter_naming_step(step):
    with pytest.raises(InvalidParameterError) as ei:
        fq.UniformQuantizer(step).apply([0.1])
    assert ei.value.name == "quantizer.step"


@pytest.mark.parametrize(
    "q",
    [fq.HysteresisQuantizer(), fq.LogarithmicQuantizer(), fq.UniformQuantizer()],
    ids=["hysteresis", "logarithmic", "uniform"],
)
@pytest.mark.parametrize("k", [0, 2])
def test_nan_in_input_raises_invalid_parameter_naming_u(q, k):
    u = np.array([0.1, -0.3, 0.5])
    u[k] = math.nan
    with pytest.raises(InvalidParameterError) as ei:
        q.apply(u)
    # The name is u, indexed by the offending sample.
    assert ei.value.name in ("u", f"u[{k}]")


def test_scenario_quantizer_is_validated_with_the_same_names():
    with pytest.raises(InvalidParameterError) as ei:
        fq.simulate(fq.Scenario(t_end=0.0, quantizer=fq.HysteresisQuantizer(0.02, 1.0)))
    assert ei.value.name == "quantizer.eps"
