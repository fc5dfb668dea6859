"""The Python face of the numerics: ``natural_frequencies``, ``explicit_dt_max``
and the explicit scheme's ``UnstableStepError``.

The numerics themselves (exact continuum frequencies, convergence orders,
energy identities, rigid-body and static limits, explicit vs implicit) are
verified in the core, next to the code: ``crates/fm_core/tests/physics_*.rs``.
These tests check that the binding hands over the core's results and errors.
"""

from __future__ import annotations

import re

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import UnstableStepError

PAPER = fq.PlantParams()
FD = "finite_difference"


@pytest.mark.parametrize("disc", [FD, "hermite"])
def test_natural_frequencies_and_dt_max_come_from_the_same_grid(disc):
    n = 12
    per_node = 1 if disc == FD else 2
    w = fq.natural_frequencies(PAPER, n, n * per_node, discretization=disc)
    # Every flexible mode of the grid, as float64, positive and ascending.
    assert w.dtype == np.float64 and w.shape == (n * per_node,)
    assert w[0] > 0 and np.all(np.diff(w) > 0)
    # The explicit limit is 2 / omega_max of the same grid and plant. omega_max
    # is the upper end of a certified bracket at most 5e-11 wide (relative),
    # and each frequency is within 1e-10 of an eigenvalue (modes/lanczos.rs),
    # so the two agree to 2e-10; dt_max is never above the limit by more
    # than the frequency's own 1e-10.
    dt_max = fq.explicit_dt_max(PAPER, n, discretization=disc)
    np.testing.assert_allclose(dt_max, 2 / w[-1], rtol=2e-10)
    assert dt_max <= 2 / w[-1] * (1 + 1e-10)


def test_natural_frequencies_arguments_are_passed_through():
    free = fq.natural_frequencies(PAPER, 16, 3)
    # The default discretisation is the Hermite elements, bit for bit.
    np.testing.assert_array_equal(
        free, fq.natural_frequencies(PAPER, 16, 3, discretization="hermite")
    )
    fd = fq.natural_frequencies(PAPER, 16, 3, discretization=FD)
    clamped = fq.natural_frequencies(PAPER, 16, 3, clamped_hub=True)
    # A clamped hub lowers every flexible frequency by O(1) relative (mode 1:
    # 32 vs 25 rad/s); the FD grid differs from the elements by its O(h^2)
    # error (1e-3 relative at N = 16): both far above rounding.
    assert np.all(clamped < free) and np.all(np.abs(fd / free - 1) > 1e-5)
    stiff = fq.natural_frequencies(fq.PlantParams(EI=4 * PAPER.EI), 16, 3)
    # The plant is passed through: w scales like sqrt(EI) (tension aside).
    assert np.all(stiff > 1.9 * free)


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
