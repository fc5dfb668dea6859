"""The two readings of Theorem 1's proof, each a :class:`Variant` holding its
conditions, rate and bound as :class:`~.formula.Formula` objects: the text a
report prints is the expression it evaluates.

``CORRECTED`` is the re-derived proof (REPRODUCTION.md, "The stability
certificate"); ``PAPER`` the formulas as printed. They share zeta_1, zeta_2,
the leakage conditions zeta_6..zeta_9 and the rate condition on mu; the
package docstring lists each difference.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..errors import invalid
from .formula import Formula

__all__ = ["CORRECTED", "PAPER", "VARIANTS", "Requirement", "Variant", "variant"]


@dataclass(frozen=True)
class Requirement:
    """One condition of the theorem: ``formula`` must be > 0 (or < 1)."""

    name: str
    equation: str
    formula: Formula
    required: str = "> 0"


def _req(name: str, equation: str, text: str, required: str = "> 0") -> Requirement:
    return Requirement(name, equation, Formula(text), required)


@dataclass(frozen=True)
class Variant:
    """A reading of the proof.

    Attributes
    ----------
    name : str
        ``"corrected"`` or ``"paper"``.
    zetas : tuple of Requirement
        zeta_1..zeta_5 of (45)-(49), functions of the symbols and s1..s7.
    chi1 : Requirement
        chi_1 < 1 of (31).
    rate_cap : Formula
        The sigma-free candidates of gamma_3 (the estimate terms).
    gamma : Formula
        The rate from gamma_1, gamma_2, gamma_3.
    alpha_factor : Formula
        alpha_inf^2 = alpha_factor epsilon/gamma, eq. (29).
    note : str or None
        What the report says about this reading.
    leakages : tuple of Requirement
        zeta_6..zeta_9, free of sigma.
    mu_rates : Requirement
        min(mu1, mu3, mu5, mu7) > 0 (eta's weights, eq. 26), free of sigma.
    """

    name: str
    zetas: tuple[Requirement, ...]
    chi1: Requirement
    rate_cap: Formula
    gamma: Formula
    alpha_factor: Formula
    note: str | None
    leakages: tuple[Requirement, ...] = (
        _req("zeta_6", "(46)", "mu2/(2 e1)"),
        _req("zeta_7", "(47)", "mu4/2"),
        _req("zeta_8", "(48)", "mu6/2"),
        _req("zeta_9", "(49)", "mu8/2"),
    )
    mu_rates: Requirement = _req("mu_rates", "(26)", "min(mu1, mu3, mu5, mu7)")

    @property
    def requirements(self) -> tuple[Requirement, ...]:
        """Every condition, in the order of the report."""
        return (*self.zetas, *self.leakages, self.chi1, self.mu_rates)


CORRECTED = Variant(
    name="corrected",
    zetas=(
        _req("zeta_1", "(45)", "c - s1 - beta rho - beta c s4 - beta c L s5"),
        _req("zeta_2", "(46)", "beta EI - s2 beta L^4"),
        _req("zeta_3", "(47)", "beta T - beta c L^2/s4 - s6 |T+k1| L"),
        _req("zeta_4", "(48)", "k - |T+k1|/s6 - s7"),
        _req("zeta_5", "(49)", "beta k_theta - beta c L^2/s5 - s3 beta L^3/3"),
    ),
    chi1=_req("chi_1", "(31)", "beta max(1+L, rho L^2/T, rho L^2/k_theta)", "< 1"),
    rate_cap=Formula("min(mu1 mu2, mu3 mu4, mu5 mu6, mu7 mu8)"),
    gamma=Formula("gamma_3/gamma_2"),
    alpha_factor=Formula("2 L/(T gamma_1)"),
    note=None,
)

PAPER = dataclasses.replace(
    CORRECTED,
    name="paper",
    zetas=(
        *CORRECTED.zetas[:2],
        _req("zeta_3", "(47)", "beta T - beta c L^2/s4 - s6 (T+k1) L"),
        _req("zeta_4", "(48)", "k - (T+k1)/s6 - s7"),
        _req("zeta_5", "(49)", "beta k_theta - beta c L/s5 + s3 beta L^2"),
    ),
    chi1=_req("chi_1", "(31)", "beta max(rho(1+L), beta L^2/T, rho L/k_theta)", "< 1"),
    rate_cap=Formula("2 min(zeta_6, zeta_7, zeta_8, zeta_9)"),
    gamma=Formula("gamma_3/gamma_1"),
    alpha_factor=Formula("2 L/(T gamma_1 beta)"),
    note=(
        "printed formulas, with the slips listed in flexquant.stability; "
        "use variant='corrected' for the re-derived proof"
    ),
)

_BY_NAME = {v.name: v for v in (CORRECTED, PAPER)}
#: The names accepted as ``variant=``.
VARIANTS = tuple(_BY_NAME)


def variant(name: str) -> Variant:
    """The variant called ``name``; raises InvalidParameterError otherwise."""
    if not isinstance(name, str) or name not in _BY_NAME:
        raise invalid("variant", repr(name), f"must be one of {', '.join(VARIANTS)}")
    return _BY_NAME[name]
