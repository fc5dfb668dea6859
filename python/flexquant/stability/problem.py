"""The scalars Theorem 1 depends on, taken from a scenario, and the quantities
of the proof evaluated from them through a :class:`~.variants.Variant`."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import cached_property
from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

from ..config import ProposedController, Scenario
from ..errors import invalid
from .constants import ProofConstants, proof_constants
from .variants import Variant, variant

__all__ = ["LAMBDA", "PerSigma", "Problem", "build_problem"]

#: A quantity at sigma s: a scalar for one s of shape (7,), an array over the
#: last axes of s of shape (7, ...).
PerSigma: TypeAlias = np.float64 | npt.NDArray[np.float64]

#: Lemma 3's constant: 0 <= |x| - x tanh(x/psi) <= LAMBDA psi.
LAMBDA = 0.2785


@dataclass(frozen=True)
class Problem:
    """The scalars the conditions depend on, and the variant that reads them.

    Attributes
    ----------
    L, EI, T, I, c, rho : float
        The plant's length, bending stiffness, tension, hub inertia, damping
        and linear density (:class:`~flexquant.PlantParams`).
    k, k_theta, beta, k1, o2, w : float
        The proposed controller's gains (:class:`~flexquant.ProposedController`).
    mu : tuple of float
        Its adaptation rates mu1..mu8.
    const : ProofConstants
        The constants of the actuator chain and disturbance.
    variant : Variant
        The reading of the proof.
    """

    L: float
    EI: float
    T: float
    I: float  # noqa: E741 - the paper's symbol
    c: float
    rho: float
    k: float
    k_theta: float
    beta: float
    k1: float
    o2: float
    w: float
    mu: tuple[float, ...]
    const: ProofConstants
    variant: Variant

    @cached_property
    def symbols(self) -> dict[str, float]:
        """The formulas' symbols without sigma."""
        C = self.const
        return {
            **{k: getattr(self, k) for k in ("L", "EI", "T", "I", "c", "rho", "k", "k_theta")},
            **{k: getattr(self, k) for k in ("beta", "k1", "o2", "w")},
            **{f"mu{i + 1}": m for i, m in enumerate(self.mu)},
            "e1": C.e1,
            "e2": C.e2,
            "r_bar": C.r_bar,
            "F_bar": C.F_bar,
        }

    @cached_property
    def fixed(self) -> dict[str, float]:
        """The symbols with the sigma-free quantities: zeta_6..zeta_9, mu_rates,
        chi_1, gamma_1, gamma_2."""
        v = dict(self.symbols)
        for req in (*self.variant.leakages, self.variant.mu_rates):
            v[req.name] = float(req.formula(v))
        # Omega_3 is dominated through the coefficients T/2 and k_theta/2 of
        # Omega_1 + Omega_2: when either is <= 0 nothing dominates it.
        chi = float(self.variant.chi1.formula(v)) if self.T > 0 and self.k_theta > 0 else math.inf
        v["chi_1"] = chi
        v["gamma_1"], v["gamma_2"] = min(1.0 - chi, 1.0), max(1.0 + chi, 1.0)
        return v

    def with_sigmas(self, s: npt.NDArray[np.float64]) -> dict[str, Any]:
        """The symbols with s1..s7 = s[0..6] (each an array over the last axes)."""
        return {**self.fixed, **{f"s{i + 1}": s[i] for i in range(7)}}

    # --- the sigma-dependent parts, vectorised over the last axis of s (7, ...)
    def zetas(self, s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        v = self.with_sigmas(s)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.array([req.formula(v) for req in self.variant.zetas], dtype=float)

    def zeta_rest(self) -> npt.NDArray[np.float64]:
        """zeta_6..zeta_9."""
        return np.array([self.fixed[req.name] for req in self.variant.leakages])

    def rates(self, s: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The five sigma-dependent candidates of gamma_3."""
        z = self.zetas(s)
        w = np.array([self.rho, self.EI, self.T, self.I, self.k_theta])
        # A zero weight (T = 0 or k_theta = 0) leaves its term of Omega
        # uncontrolled: that candidate gives no positive rate.
        scale = np.where(w > 0, 2.0 / np.where(w > 0, w, 1.0), 0.0)
        with np.errstate(invalid="ignore"):
            return z * scale.reshape((5,) + (1,) * (z.ndim - 1))

    def rate_cap(self) -> float:
        """The sigma-free candidates of gamma_3 (the adaptive-estimate terms)."""
        return float(self.variant.rate_cap(self.fixed))

    def epsilon(self, s: npt.NDArray[np.float64]) -> PerSigma:
        s1, s2, s3, _, _, _, s7 = s
        C, m, b = self.const, self.mu, self.beta
        fixed = (
            self.w / C.e1
            + m[1] / 2.0 * C.e1
            + m[3] / 2.0 * self.I**2
            + LAMBDA * C.r_bar * self.o2
            + m[5] / 2.0 * C.r_bar**2
            + m[7] / 2.0 * self.T**2
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            eps: PerSigma = (
                fixed + C.e2**2 / s7 + (1.0 / s1 + b / s2 + b / s3) * self.L * C.F_bar**2
            )
        return eps

    def chi1(self) -> float:
        return self.fixed["chi_1"]

    def gammas(self) -> tuple[float, float]:
        return self.fixed["gamma_1"], self.fixed["gamma_2"]

    def gamma3(self, s: npt.NDArray[np.float64]) -> PerSigma:
        g3: PerSigma = np.minimum(np.min(self.rates(s), axis=0), self.rate_cap())
        return g3

    def gamma(self, s: npt.NDArray[np.float64]) -> PerSigma:
        """The rate of dOmega/dt <= -gamma Omega + epsilon (the variant's formula)."""
        g: PerSigma = self.variant.gamma({**self.fixed, "gamma_3": self.gamma3(s)})
        return g

    def bound_factor(self) -> float:
        """alpha_inf^2 = bound_factor * epsilon / gamma (eq. 29); inf when the
        formula's denominator is not positive."""
        try:
            f = float(self.variant.alpha_factor(self.fixed))
        except ZeroDivisionError:
            return math.inf
        return f if f > 0 else math.inf


def _real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


#: The gains Theorem 1 is evaluated for beyond the simulator's range, with a
#: stand-in value the core accepts. The core needs k, k_theta > 0, k1 >= 0 and
#: mu_i > 0 to run the law; the proof's report is defined for any finite
#: values, and outside that range names the condition that fails (zeta_4,
#: zeta_5, chi_1, mu_rates, zeta_6..zeta_9; for k1 < -T the |T + k1| of the
#: corrected (47)-(48)) instead of raising.
_PROOF_RANGE = {"k": 1.0, "k_theta": 1.0, "k1": 0.0, "mu": (1.0,) * 8}


def _check_gains(ctl: ProposedController) -> tuple[float, ...]:
    """Validates the controller: the core's rules, except for the gains in
    ``_PROOF_RANGE``, which need only be finite (mu_i >= 0). Returns mu."""
    ctl.replace(**_PROOF_RANGE).validate()
    for name in ("k", "k_theta", "k1"):
        v = getattr(ctl, name)
        if not (_real(v) and math.isfinite(v)):
            raise invalid(f"controller.{name}", repr(v), "must be finite")
    mu = tuple(ctl.mu)
    if len(mu) != 8 or not all(_real(m) and math.isfinite(m) and m >= 0 for m in mu):
        raise invalid("controller.mu", repr(ctl.mu), "needs 8 finite values >= 0")
    return tuple(float(m) for m in mu)


def build_problem(scenario: Scenario, variant_name: str) -> Problem:
    """The scalars of ``scenario`` read by the variant called ``variant_name``.
    The plant and the controller are validated by the core (see
    ``_PROOF_RANGE`` for the gains the proof takes beyond it)."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a flexquant.Scenario, got {type(scenario).__name__}")
    var = variant(variant_name)
    ctl = scenario.controller
    if not isinstance(ctl, ProposedController):
        raise invalid(
            "controller",
            None,
            f"Theorem 1 covers the proposed controller (ProposedController), got "
            f"{type(ctl).__name__}",
        )
    p = scenario.plant
    p.validate()
    mu = _check_gains(ctl)
    return Problem(
        L=float(p.L),
        EI=float(p.EI),
        T=float(p.T),
        I=float(p.I),
        c=float(p.c),
        rho=float(p.rho),
        k=float(ctl.k),
        k_theta=float(ctl.k_theta),
        beta=float(ctl.beta),
        k1=float(ctl.k1),
        o2=float(ctl.o2),
        w=float(ctl.w),
        mu=mu,
        const=proof_constants(scenario),
        variant=var,
    )
