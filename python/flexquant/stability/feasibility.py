"""Closed-form feasibility of the corrected conditions: whether any
sigma_1..sigma_7 > 0 satisfies them, and a strictly feasible sigma when one
does (the search's starting point)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .formula import Formula
from .variants import CORRECTED, Variant

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["CLOSED_FORM", "SIGMA_MAX", "SIGMA_MIN", "Certifiability", "ClosedForm", "closed_form"]

#: The box of each sigma (log-uniform bounds of the search, and the clip of
#: the closed form's feasible start).
SIGMA_MIN, SIGMA_MAX = 1e-12, 1e12


@dataclass(frozen=True)
class Certifiability:
    """Whether some sigma_1..sigma_7 > 0 satisfies every condition (corrected
    proof), decided in closed form.

    sigma_1, sigma_2, sigma_3, sigma_7 only cost (they can shrink towards 0),
    so the conditions hold for some sigma exactly when::

      chi_1 < 1, mu_i > 0, k > 0, k_theta > 0,
      Phi_k = T - (T + k1)^2 L / (beta k) > 0                (zeta_3 with zeta_4)
      Phi_c = c - beta rho - beta c^2 L^2 / Phi_k
                - beta c^2 L^3 / k_theta > 0                  (zeta_1 with zeta_3..5)

    (sigma_4 > c L^2 / Phi_k is what zeta_3 and zeta_4 leave, sigma_5 >
    c L^2 / k_theta what zeta_5 leaves; zeta_1 must afford both).

    Attributes
    ----------
    certifiable : bool
        Whether some sigma satisfies every condition.
    limiting : str
        The condition that decides it (``"chi_1"``, ``"mu3"``, ``"zeta_3"``,
        ``"zeta_1"``, ...): the first that fails, or the last one checked.
    margin : float
        That condition's margin (Phi_k / T for zeta_3, Phi_c / c for zeta_1,
        1 - chi_1 for chi_1, the rate itself for a mu); > 0 when it holds.
    reason : str
        The verdict in words, with the numbers.
    """

    certifiable: bool
    limiting: str
    margin: float
    reason: str


@dataclass(frozen=True)
class ClosedForm:
    """The closed-form feasibility of one variant's conditions.

    decide : the full verdict (chi_1, the mu, then the sigma part).
    sigmas_exist : whether zeta_1..zeta_5 can all be made positive.
    feasible_start : a strictly feasible sigma when ``sigmas_exist`` holds.
    """

    decide: Callable[[Problem], Certifiability]
    sigmas_exist: Callable[[Problem], Certifiability]
    feasible_start: Callable[[Problem], npt.NDArray[np.float64]]


def _decide(pr: Problem) -> Certifiability:
    chi = pr.chi1()
    if not chi < 1.0:
        return Certifiability(
            False,
            "chi_1",
            1.0 - chi,
            f"chi_1 = {chi:.4g} >= 1: Omega_3 is not dominated, gamma_1 <= 0 "
            f"(needs {pr.variant.chi1.formula} < 1)",
        )
    for i, m in enumerate(pr.mu):
        if not m > 0:
            return Certifiability(False, f"mu{i + 1}", m, f"mu{i + 1} = {m:g} must be > 0")
    return _sigmas_exist(pr)


#: What zeta_3 and zeta_4 leave of beta T once sigma_6 is chosen best.
PHI_K = Formula("T - (T+k1)^2 L/(beta k)")
#: The k below which Phi_k <= 0.
K_MIN = Formula("(T+k1)^2 L/(beta T)")
#: What zeta_1 must pay for zeta_3..zeta_5 at the smallest sigma_4, sigma_5.
PHI_C_COST = Formula("beta rho + beta c^2 L^2/Phi_k + beta c^2 L^3/k_theta")


def _sigmas_exist(pr: Problem) -> Certifiability:
    T, c, rho, b, k, kt = pr.T, pr.c, pr.rho, pr.beta, pr.k, pr.k_theta
    if not k > 0:
        return Certifiability(False, "zeta_4", k, f"zeta_4 needs k > 0 (k = {k:g})")
    if not kt > 0:
        return Certifiability(False, "zeta_5", kt, f"zeta_5 needs k_theta > 0 ({kt:g})")
    phi_k = PHI_K(pr.symbols)
    if not phi_k > 0:
        kmin = K_MIN(pr.symbols) if T > 0 else math.inf
        return Certifiability(
            False,
            "zeta_3",
            phi_k / T if T > 0 else -math.inf,
            f"zeta_3 and zeta_4 cannot both hold: need k > {K_MIN} = {kmin:.4g} (k = {k:g})",
        )
    need = PHI_C_COST({**pr.symbols, "Phi_k": phi_k})
    phi_c = c - need
    if not phi_c > 0:
        return Certifiability(
            False,
            "zeta_1",
            phi_c / c if c > 0 else -math.inf,
            f"zeta_1 cannot hold with zeta_3..zeta_5: the damping c = {c:g} "
            f"must exceed {PHI_C_COST} = {need:.4g} (beta rho alone = {b * rho:.4g})",
        )
    return Certifiability(
        True,
        "zeta_1",
        phi_c / c,
        f"certifiable: Phi_k = {phi_k:.4g} (of T = {T:g}), Phi_c = {phi_c:.4g} (of c = {c:g})",
    )


def _feasible_start(pr: Problem) -> npt.NDArray[np.float64]:
    """A strictly feasible sigma built from the closed-form construction."""
    L, T, c, b, k, kt = pr.L, pr.T, pr.c, pr.beta, pr.k, pr.k_theta
    a = abs(T + pr.k1)
    s4min, s5min = c * L * L / PHI_K(pr.symbols), c * L * L / kt
    slack = pr.c - b * pr.rho - b * c * s4min - b * c * L * s5min
    grow = min(1.0, 0.5 * slack / (b * c * s4min + b * c * L * s5min))
    s4, s5 = s4min * (1 + grow), s5min * (1 + grow)
    s1 = 0.5 * (pr.c - b * pr.rho - b * c * s4 - b * c * L * s5)
    if a > 0:
        lo, hi = a / k, b * (T - c * L * L / s4) / (a * L)
        s6 = math.sqrt(lo * hi)
        s7 = 0.5 * (k - a / s6)
    else:
        s6, s7 = 1.0, 0.5 * k
    s2 = 0.5 * pr.EI / L**4
    s3 = 0.5 * (kt - c * L * L / s5) * 3.0 / L**3
    sigmas: npt.NDArray[np.float64] = np.clip(
        np.array([s1, s2, s3, s4, s5, s6, s7]), SIGMA_MIN, SIGMA_MAX
    )
    return sigmas


#: The closed form of the corrected conditions.
CLOSED_FORM = ClosedForm(decide=_decide, sigmas_exist=_sigmas_exist, feasible_start=_feasible_start)

#: The variants that have a closed form, by name.
_CLOSED_FORMS = {CORRECTED.name: CLOSED_FORM}


def closed_form(v: Variant) -> ClosedForm | None:
    """The closed-form feasibility of the variant ``v``'s conditions, if it
    has one (the corrected proof does, the printed one does not).

    Parameters
    ----------
    v : Variant
        The reading of the proof.

    Returns
    -------
    ClosedForm or None
    """
    return _CLOSED_FORMS.get(v.name)
