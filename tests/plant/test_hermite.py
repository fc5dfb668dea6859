"""The Hermite cubic element discretisation through the Python API: nodal
initial data, the recorded profile, and the errors naming the discretisation
or a bad initial slope.

Its numerics (fourth-order frequencies, the nodally exact static tip, the
energy identity, the rigid-body limit, explicit vs implicit, agreement with
N = 256 finite differences, the slopes estimated from nodal values) are
verified in the core: ``crates/fm_core/tests/physics_*.rs``.
"""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest

PAPER = fq.PlantParams()
H = "hermite"


def test_nodal_initial_data_gives_the_polynomial_trajectory():
    """``alpha_nodes`` (a callable) hands the core nodal values without slopes;
    its difference estimate of the slopes (verified in the core) is exact for
    the paper's quadratic shape, so the run is the polynomial form's."""
    common = dict(n_nodes=16, dt=1e-4, t_end=0.05, discretization=H, store_profile=False)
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
