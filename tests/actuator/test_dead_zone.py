"""The actuator dead zone of eq. (6):

    D(v) = g (v - l1) for v > l1,  0 for l2 <= v <= l1,  g (v - l2) for v < l2,

with g > 0 and l1 > 0 > l2 (docs/user_guide/model.md, section 2); with ``one_sided=True`` a
side of zero width is switched off.
"""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError
from hypothesis import given
from hypothesis import strategies as st

gs = st.floats(-2.0, 2.0).map(lambda x: 10.0**x)  # slope in [0.01, 100]
l1s = st.floats(-3.0, 1.0).map(lambda x: 10.0**x)  # l1 in [1e-3, 10]
l2s = st.floats(-3.0, 1.0).map(lambda x: -(10.0**x))  # l2 in [-10, -1e-3]
fracs = st.lists(st.floats(0.0, 1.0), min_size=1, max_size=50).map(np.asarray)
# distance beyond an edge: 1e-3 .. 100
beyond = st.lists(st.floats(-3.0, 2.0), min_size=1, max_size=50).map(
    lambda x: 10.0 ** np.asarray(x)
)


def _d(g, l1, l2, v, one_sided=False):
    return fq.DeadZone(g, l1, l2, one_sided=one_sided).apply(np.asarray(v, dtype=float))


@given(gs, l1s, l2s, fracs)
def test_zero_inside_band_including_edges(g, l1, l2, f):
    v = np.concatenate([l2 + f * (l1 - l2), [l1, l2, 0.0]])
    v = np.clip(v, l2, l1)  # l2 + f*(l1 - l2) may round a hair outside
    assert np.all(_d(g, l1, l2, v) == 0.0)


@given(gs, l1s, l2s, beyond)
def test_slope_g_above_band_by_finite_differences(g, l1, l2, dist):
    v = l1 + dist
    y = _d(g, l1, l2, v)
    np.testing.assert_allclose(y, g * (v - l1), rtol=1e-12, atol=0.0)
    # D is linear beyond the edge, so a central difference has no truncation
    # error; h keeps v - h above l1 and the roundoff (~1e-16 |D| / h) small.
    h = np.minimum(1e-4 * np.abs(v), dist / 4.0)
    fd = (_d(g, l1, l2, v + h) - _d(g, l1, l2, v - h)) / (2.0 * h)
    np.testing.assert_allclose(fd, g, rtol=1e-8)


@given(gs, l1s, l2s, beyond)
def test_slope_g_below_band_by_finite_differences(g, l1, l2, dist):
    v = l2 - dist
    y = _d(g, l1, l2, v)
    np.testing.assert_allclose(y, g * (v - l2), rtol=1e-12, atol=0.0)
    h = np.minimum(1e-4 * np.abs(v), dist / 4.0)
    fd = (_d(g, l1, l2, v + h) - _d(g, l1, l2, v - h)) / (2.0 * h)
    np.testing.assert_allclose(fd, g, rtol=1e-8)


@given(gs, l1s, l2s, st.lists(st.floats(-12.0, -3.0), min_size=1, max_size=20))
def test_continuous_at_both_band_edges(g, l1, l2, log_h):
    h = 10.0 ** np.asarray(log_h)
    for edge in (l1, l2):
        assert _d(g, l1, l2, [edge])[0] == 0.0
        for v in (edge + h, edge - h):
            # |D(edge +- h)| <= g h, up to the rounding of edge +- h itself.
            slack = 4.0 * np.spacing(abs(edge))
            assert np.all(np.abs(_d(g, l1, l2, v)) <= g * (h + slack) * (1.0 + 1e-12))


def test_asymmetric_band_of_the_quanser_rig():
    # l1 = 0.1, l2 = -0.2, g = 1: no motion for inputs from -0.2 to 0.1.
    v = np.array([-0.2, -0.15, -0.05, 0.0, 0.05, 0.1, 0.15, 0.3, -0.25, -0.5])
    want = np.array([0, 0, 0, 0, 0, 0, 0.05, 0.2, -0.05, -0.3])
    np.testing.assert_allclose(_d(1.0, 0.1, -0.2, v), want, rtol=1e-12, atol=1e-15)
    # Not odd: the same magnitude moves the hub on one side only.
    assert _d(1.0, 0.1, -0.2, [0.15])[0] > 0.0
    assert _d(1.0, 0.1, -0.2, [-0.15])[0] == 0.0


@given(gs, l2s, fracs, beyond)
def test_one_sided_with_l1_zero_passes_positive_side_with_slope_g(g, l2, f, dist):
    # l1 = 0 with one_sided: no band on the positive side, D(v) = g v there.
    assert np.all(_d(g, 0.0, l2, l2 * f, one_sided=True) == 0.0)  # [l2, 0]
    np.testing.assert_allclose(_d(g, 0.0, l2, dist, one_sided=True), g * dist, rtol=1e-12)
    np.testing.assert_allclose(
        _d(g, 0.0, l2, l2 - dist, one_sided=True), -g * dist, rtol=1e-9, atol=0.0
    )


def test_one_sided_other_side_and_both_sides_off():
    np.testing.assert_allclose(
        _d(2.0, 0.2, 0.0, [-1.0, 0.0, 0.1, 0.2, 1.0], one_sided=True),
        [-2.0, 0.0, 0.0, 0.0, 1.6],
        rtol=1e-12,
    )
    v = np.linspace(-3.0, 3.0, 13)
    np.testing.assert_allclose(_d(1.5, 0.0, 0.0, v, one_sided=True), 1.5 * v, rtol=1e-12)


def test_l1_zero_without_one_sided_is_rejected():
    with pytest.raises(InvalidParameterError) as ei:
        _d(1.0, 0.0, -0.2, [0.1])
    assert ei.value.name == "dead_zone.l1"


@pytest.mark.parametrize(
    ("g", "l1", "l2", "one_sided", "name"),
    [
        (0.0, 0.2, -0.2, False, "dead_zone.g"),
        (-1.0, 0.2, -0.2, False, "dead_zone.g"),
        (math.nan, 0.2, -0.2, False, "dead_zone.g"),
        (math.inf, 0.2, -0.2, False, "dead_zone.g"),
        (1.0, 0.0, -0.2, False, "dead_zone.l1"),
        (1.0, -0.1, -0.2, False, "dead_zone.l1"),
        (1.0, math.nan, -0.2, False, "dead_zone.l1"),
        (1.0, math.inf, -0.2, False, "dead_zone.l1"),
        (1.0, 0.2, 0.0, False, "dead_zone.l2"),
        (1.0, 0.2, 0.1, False, "dead_zone.l2"),
        (1.0, 0.2, math.nan, False, "dead_zone.l2"),
        (1.0, 0.2, -math.inf, False, "dead_zone.l2"),
        (0.0, 0.0, -0.2, True, "dead_zone.g"),
        (1.0, -0.1, -0.2, True, "dead_zone.l1"),
        (1.0, math.nan, 0.0, True, "dead_zone.l1"),
        (1.0, 0.0, 0.1, True, "dead_zone.l2"),
        (1.0, 0.0, math.nan, True, "dead_zone.l2"),
    ],
)
def test_bad_parameters_raise_invalid_parameter_naming_it(g, l1, l2, one_sided, name):
    with pytest.raises(InvalidParameterError) as ei:
        _d(g, l1, l2, [0.5], one_sided=one_sided)
    assert ei.value.name == name
    assert isinstance(ei.value, ValueError)
    # The simulation validates the chain with the same names, before running.
    with pytest.raises(InvalidParameterError) as ei:
        fq.simulate(fq.Scenario(t_end=0.0, dead_zone=fq.DeadZone(g, l1, l2, one_sided)))
    assert ei.value.name == name


@pytest.mark.parametrize("k", [0, 1])
def test_nan_in_input_raises_invalid_parameter_naming_v(k):
    v = np.array([0.5, -0.5])
    v[k] = math.nan
    with pytest.raises(InvalidParameterError) as ei:
        fq.DeadZone().apply(v)
    assert ei.value.name in ("v", f"v[{k}]")
