"""Exact natural frequencies of the hub-beam flexible manipulator (continuum).

Model (undamped, unforced), ``z in [0, L]``, ``kappa = alpha + z * theta``::

    rho kappa_tt = -EI alpha_zzzz + T alpha_zz
    alpha(0) = alpha_z(0) = 0,  alpha_zz(L) = 0,  T alpha_z(L) = EI alpha_zzz(L)
    I theta_tt - EI alpha_zz(0) - T alpha(L) = 0

Consistency check (done by hand): taking the first variation of
``int (KE - PE) dt`` with ``KE = rho/2 int kappa_t^2 + I/2 theta_t^2`` and
``PE = EI/2 int alpha_zz^2 + T/2 int alpha_z^2`` and integrating by parts
gives exactly the beam PDE, the two free-end conditions as natural boundary
conditions, and the hub equation ``I theta_tt + rho int z kappa_tt dz = 0``;
substituting the PDE into the last integral and integrating by parts twice
(using the tip conditions) yields ``-EI alpha_zz(0) - T alpha(L)``.  So the
system is conservative and self-adjoint, and the stated model is correct.

Characteristic equation.  Put ``alpha = phi(z) e^{iwt}``, ``theta = Th
e^{iwt}`` and ``K = phi + z Th`` (absolute shape).  Since ``K'' = phi''`` the
PDE becomes ``EI K'''' - T K'' - rho w^2 K = 0`` with roots ``+-s1``, ``+-i
s2`` where ``s1^2, s2^2 = (+-T + sqrt(T^2 + 4 EI rho w^2)) / (2 EI)``.  The
conditions become ``K(0) = 0``, ``K'(0) = Th``, ``K''(L) = 0``,
``EI K'''(L) = T (K'(L) - Th)`` and the hub row
``-I w^2 Th - EI K''(0) - T (K(L) - L Th) = 0``: a 5x5 homogeneous linear
system whose determinant must vanish.  A clamped hub (``Th = 0``) drops the
hub row and the ``Th`` column (4x4).  To avoid overflow we use the bounded
basis ``K = A e^{-s1 z} + B e^{s1 (z - L)} + C cos(s2 z) + D sin(s2 z)``
instead of cosh/sinh (same span for ``s1 > 0``); its entries are analytic
in ``w > 0``, so the determinant has no poles.  Rows and columns are then
equilibrated by positive factors, which leaves the sign pattern intact.
"""

import numpy as np
from scipy.linalg import svdvals
from scipy.optimize import brentq

__all__ = ["characteristic_matrix", "exact_frequencies"]


def _wavenumbers(w, EI, T, rho):
    root = np.sqrt(T * T + 4.0 * EI * rho * w * w)
    s1 = np.sqrt((T + root) / (2.0 * EI))
    # -T + root written cancellation-free.
    s2 = np.sqrt(4.0 * EI * rho * w * w / (T + root) / (2.0 * EI))
    return s1, s2


def characteristic_matrix(w, L, EI, T, I, rho, clamped_hub=False):
    """Equilibrated characteristic matrix at angular frequency ``w``.

    Parameters
    ----------
    w : float
        Angular frequency (rad/s), ``w > 0``.
    L, EI, T, I, rho : float
        Beam length, flexural rigidity, tension, hub inertia, mass per length.
    clamped_hub : bool, optional
        If True the hub is held fixed (``theta = 0``) and the 4x4 matrix of
        the clamped-free beam is returned.

    Returns
    -------
    numpy.ndarray
        Matrix acting on ``(A, B, C, D[, Th])``, singular exactly at natural
        frequencies; rows and columns scaled to unit max-abs entry.
    """
    a, b = _wavenumbers(w, EI, T, rho)
    E = np.exp(-a * L)
    c, s = np.cos(b * L), np.sin(b * L)
    g1 = EI * a * b * b  # = EI a^3 - T a
    g2 = EI * b * a * a  # = EI b^3 + T b
    M = np.array(
        [
            [1.0, E, 1.0, 0.0, 0.0],  # K(0) = 0
            [-a, a * E, 0.0, b, -1.0],  # K'(0) = Th
            [a * a * E, a * a, -b * b * c, -b * b * s, 0.0],  # K''(L) = 0
            [-g1 * E, g1, g2 * s, -g2 * c, T],  # EI K''' = T(K'-Th)
            [
                -EI * a * a - T * E,
                -EI * a * a * E - T,  # hub equation
                EI * b * b - T * c,
                -T * s,
                T * L - I * w * w,
            ],
        ]
    )
    if clamped_hub:
        M = M[:4, :4]
    M = M / np.abs(M).max(axis=1, keepdims=True)
    return M / np.abs(M).max(axis=0, keepdims=True)


def exact_frequencies(L, EI, T, I, rho, count=5, clamped_hub=False):
    """First ``count`` flexible natural frequencies of the continuum model.

    Parameters
    ----------
    L, EI, T, I, rho : float
        Beam length, flexural rigidity, tension, hub inertia, mass per length.
    count : int, optional
        Number of frequencies to return.
    clamped_hub : bool, optional
        Hold the hub fixed (clamped-free beam) instead of free on its inertia.

    Returns
    -------
    numpy.ndarray
        Positive angular frequencies (rad/s), ascending; the rigid-body mode
        ``w = 0`` of the free hub is excluded.

    Notes
    -----
    The determinant is scanned on a uniform grid in ``q = L (rho w^2 /
    EI)^(1/4)`` (step 0.01, roots are ~pi apart in ``q``); each sign change
    is refined with :func:`scipy.optimize.brentq` and accepted only if the
    smallest singular value of the equilibrated matrix is below ``1e-9``
    of the largest.
    """
    scale = np.sqrt(EI / rho) / L**2  # w = scale * q^2

    def det(q):
        return np.linalg.det(characteristic_matrix(scale * q * q, L, EI, T, I, rho, clamped_hub))

    roots, step = [], 0.01
    q0, f0 = step, det(step)
    while len(roots) < count:
        if q0 > 1e4:
            raise RuntimeError("root scan did not find enough frequencies")
        q1 = q0 + step
        f1 = det(q1)
        if f0 == 0.0:
            f0 = det(q0 * (1 + 1e-9))
        if np.sign(f0) != np.sign(f1):
            q = brentq(det, q0, q1, xtol=1e-15 * q1, rtol=1e-14, maxiter=200)
            sv = svdvals(characteristic_matrix(scale * q * q, L, EI, T, I, rho, clamped_hub))
            if sv[-1] < 1e-9 * sv[0]:
                roots.append(scale * q * q)
        q0, f0 = q1, f1
    return np.array(roots)
