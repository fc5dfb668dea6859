"""Tests for :mod:`reference_modes` against an independent Ritz model."""

import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import legendre as leg
from scipy.linalg import eigh

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reference_modes import characteristic_matrix, exact_frequencies

PAPER = {"L": 0.419, "EI": 0.157, "T": 0.01, "I": 0.0038, "rho": 0.1}
CANTILEVER_BETA_L = np.array([1.875104, 4.694091, 7.854757, 10.995541, 14.137168])


def ritz_frequencies(L, EI, T, I, rho, count=5, clamped_hub=False, n=24):
    """Rayleigh-Ritz frequencies with ``alpha = sum c_j x^2 P_j(2x - 1)``.

    Parameters
    ----------
    L, EI, T, I, rho : float
        Model parameters.
    count : int, optional
        Number of flexible frequencies returned.
    clamped_hub : bool, optional
        Drop the hub degree of freedom.
    n : int, optional
        Number of shifted-Legendre admissible functions.

    Returns
    -------
    numpy.ndarray
        Ascending flexible angular frequencies (rad/s).
    """
    t, wq = leg.leggauss(2 * n + 10)  # exact for the degree <= 2n+2 integrands
    x, wq = (t + 1) / 2, wq / 2
    eye = np.eye(n)
    P = np.array([leg.legval(t, e) for e in eye])
    dP = np.array([leg.legval(t, leg.legder(e)) for e in eye]) * 2
    ddP = np.array([leg.legval(t, leg.legder(e, 2)) for e in eye]) * 4
    phi = x**2 * P
    phi_z = (2 * x * P + x**2 * dP) / L
    phi_zz = (2 * P + 4 * x * dP + x**2 * ddP) / L**2
    W = wq * L
    K = EI * (phi_zz * W) @ phi_zz.T + T * (phi_z * W) @ phi_z.T
    M = rho * (phi * W) @ phi.T
    if not clamped_hub:
        m_t = rho * (phi * W) @ (x * L)
        M = np.block([[M, m_t[:, None]], [m_t[None, :], rho * L**3 / 3 + I]])
        K = np.pad(K, ((0, 1), (0, 1)))
    lam = eigh(K, M, eigvals_only=True)
    w = np.sqrt(np.abs(lam))
    return w[1 : count + 1] if not clamped_hub else w[:count]


@pytest.mark.parametrize("clamped", [False, True])
def test_matches_ritz(clamped):
    exact = exact_frequencies(**PAPER, clamped_hub=clamped)
    ritz = ritz_frequencies(**PAPER, clamped_hub=clamped)
    # 24-function Ritz is accurate to ~1e-10 (round-off floor ~1e-9); 1e-6 is the spec.
    np.testing.assert_allclose(ritz, exact, rtol=1e-6)
    assert np.all(np.diff(exact) > 0) and exact[0] > 0


def test_ritz_converged():
    a = ritz_frequencies(**PAPER, n=20)
    b = ritz_frequencies(**PAPER, n=28)
    # Converged to the ~1e-9 round-off floor of the ill-conditioned Legendre mass matrix.
    np.testing.assert_allclose(a, b, rtol=1e-8)


@pytest.mark.parametrize("clamped", [False, True])
def test_roots_are_singular(clamped):
    for w in exact_frequencies(**PAPER, clamped_hub=clamped):
        sv = np.linalg.svd(characteristic_matrix(w, **PAPER, clamped_hub=clamped), compute_uv=False)
        # Equilibrated matrix of O(1) entries: a true root is singular to round-off.
        assert sv[-1] < 1e-10 * sv[0]


def test_cantilever_without_tension():
    p = {**PAPER, "T": 0.0}
    w = exact_frequencies(**p, clamped_hub=True)
    expected = (CANTILEVER_BETA_L / p["L"]) ** 2 * np.sqrt(p["EI"] / p["rho"])
    # Tabulated beta_n L carry 7 digits (rel. rounding <= 3e-7, doubled in w).
    np.testing.assert_allclose(w, expected, rtol=1e-6)


def test_heavy_hub_tends_to_clamped():
    free = exact_frequencies(**{**PAPER, "I": 1e6})
    clamped = exact_frequencies(**PAPER, clamped_hub=True)
    # Shift scales like beam inertia / I ~ 1e-8, so 1e-6 is a safe bound.
    np.testing.assert_allclose(free, clamped, rtol=1e-6)


def test_free_hub_stiffer_than_clamped():
    free = exact_frequencies(**PAPER)
    clamped = exact_frequencies(**PAPER, clamped_hub=True)
    # Strict inequality; the gap is O(1) relative, so no tolerance is needed.
    assert np.all(free > clamped)
