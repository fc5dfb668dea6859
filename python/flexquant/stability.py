"""Theorem 1 of the paper as a tool: are a scenario's gains certified by the
Lyapunov argument, and what bounds does the certificate promise?

The proof (Appendices A-C) bounds the derivative of

    Omega = Omega_1 + Omega_2 + Omega_3 + eta
    Omega_1 = 1/2 rho Int kappa_t^2 + 1/2 EI Int alpha_zz^2 + 1/2 T Int alpha_z^2
    Omega_2 = 1/2 I u_a^2 + 1/2 k_theta theta_n^2
    Omega_3 = beta rho Int kappa_t (alpha + z theta_n)
    eta     = e1~^2/(2 mu1 e1) + I~^2/(2 mu3) + r~^2/(2 mu5) + T~^2/(2 mu7)

by Young's inequality with free constants sigma_1..sigma_7 > 0, and asks for

    zeta_1..zeta_5 > 0  (eqs. 45-49)       zeta_6..zeta_9 = mu_{2,4,6,8}/(2 e1 | 2) > 0
    chi_1 < 1           (eq. 31; gamma_1 = 1 - chi_1 > 0)

Then dOmega/dt <= -gamma Omega + epsilon, and the ultimate bounds (29)-(30)
follow. :func:`check` evaluates all of it for a scenario; with ``sigmas=None``
it searches sigma_1..sigma_7. :func:`certifiable` decides in closed form
whether any sigma exists (used by ``sweep(certify=True)``).

Corrections to the printed proof
--------------------------------
Re-deriving the appendix (REPRODUCTION.md, "The stability certificate",
gives the steps) reproduces its structure, with these slips fixed in the
default ``variant="corrected"``; ``variant="paper"`` evaluates the printed
formulas as they stand, for comparison.

1. eq. (31): Int_0^L L |kappa_t theta_n| dz <= L/2 Int kappa_t^2 + L^2/2 theta_n^2
   (the integral of theta_n^2 over [0, L] gives L theta_n^2), so the theta_n^2
   term of |Omega_3| is beta rho L^2/2 theta_n^2, not beta rho L/2.
2. chi_1 of (31): dividing the three coefficients of |Omega_3| by those of
   Omega_1 + Omega_2 (rho/2, T/2, k_theta/2) gives
   chi_1 = beta max(1 + L, rho L^2/T, rho L^2/k_theta); the paper prints
   beta max(rho(1 + L), beta L^2/T, rho L/k_theta).
3. eqs. (41), (49): the damping cross term gives beta c L^2/sigma_5 theta_n^2
   (same missing L as in 1), and the disturbance cross term
   beta Int F z theta_n <= beta sigma_3 (L^3/3) theta_n^2 + beta/sigma_3 Int F^2
   is a *cost*: zeta_5 = beta (k_theta - c L^2/sigma_5 - sigma_3 L^3/3). The
   paper's (49) adds + sigma_3 beta L^2 (sign slip between (41) and (44)).
4. eqs. (47)-(48): the coupling -(T + k1) u_a alpha_L is bounded with |T + k1|
   (the paper's T + k1 assumes k1 > -T).
5. gamma_3 of (51): eta carries the weights 1/(2 mu1 e1), 1/(2 mu3), ..., so the
   estimate terms give mu1 mu2, mu3 mu4, mu5 mu6, mu7 mu8, not 2 zeta_6..2 zeta_9.
6. eq. (51): from Omega <= gamma_2 (Omega_1 + Omega_2 + eta) the rate is
   gamma = gamma_3 / gamma_2; the paper's gamma_3 / gamma_1 overstates it.
7. eq. (54): Omega_1 contains 1/2 T Int alpha_z^2 without beta, so
   |alpha| <= sqrt(2 L epsilon / (T gamma_1 gamma)); the paper's extra beta in
   the denominator only loosens (29) (beta < 1 here).
Also (37) prints I u_a u_a_t^2 for I u_a u_a_t, and (39) u_a e2 + u_a r_bar
for |u_a| (e2 + r_bar); neither changes a condition. The estimate rates
mu1, mu3, mu5, mu7 must be > 0 for eta (26) to be defined; the report lists
that as the condition "mu_rates".

The proof treats the controller as continuous in time; a sampled controller
(``scenario.ts`` set) is outside it, and the report says so.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import (
    FieldDisturbance,
    HysteresisQuantizer,
    LogarithmicQuantizer,
    NoDisturbance,
    ProposedController,
    Scenario,
    SeparableDisturbance,
    SineDisturbance,
    UniformQuantizer,
    grid,
)
from .errors import InvalidParameterError

__all__ = [
    "VARIANTS",
    "Certifiability",
    "Condition",
    "ProofConstants",
    "StabilityReport",
    "certifiable",
    "check",
    "proof_constants",
]

#: Lemma 3's constant: 0 <= |x| - x tanh(x/psi) <= LAMBDA psi.
LAMBDA = 0.2785
VARIANTS = ("corrected", "paper")
OBJECTIVES = ("bound", "rate")
#: Search box for each sigma (log-uniform bounds).
SIGMA_MIN, SIGMA_MAX = 1e-12, 1e12


# ---------------------------------------------------------------- constants


@dataclass(frozen=True)
class ProofConstants:
    """The constants of the proof, derived from the scenario.

    g : dead-zone slope (1 without a dead zone).
    d : width below which q1 = 1 and q2 = Q(u_d) - u_d (eqs. 12-13).
    q1_min : inf of Q(u)/u over |u| >= d.
    q_min = g q1_min, e1 = 1/q_min, q2_bar = sup |Q(u) - u| over |u| < d,
    e2 = g q2_bar, r_bar = sup |r| (eq. 14) = g max(l1, -l2),
    F_bar = sup |F(z, t)| (Assumption 1).
    """

    g: float
    d: float
    q1_min: float
    q_min: float
    e1: float
    q2_bar: float
    e2: float
    r_bar: float
    F_bar: float
    derivation: tuple[str, ...]


def _quantizer_constants(q: Any) -> tuple[float, float, float, str]:
    """(d, q1_min, q2_bar, how) for a quantizer config."""
    if q is None:
        return 0.0, 1.0, 0.0, "no quantizer: Q(u) = u, q1 = 1, q2 = 0"
    if isinstance(q, HysteresisQuantizer):
        delta = q.delta
        # |u| >= u_min: the output is a level within the sector (1 +- delta)|u|;
        # |u| < u_min: Q is 0 or u_min sgn(u), so |Q - u| < u_min.
        return (
            q.u_min,
            1.0 - delta,
            q.u_min,
            f"hysteresis quantizer: d = u_min = {q.u_min:g}, q1 >= 1 - delta = {1 - delta:.6g}, "
            f"|q2| < u_min",
        )
    if isinstance(q, LogarithmicQuantizer):
        delta = q.delta
        d = q.u_min / (1.0 + delta)
        return (
            d,
            1.0 - delta,
            d,
            f"logarithmic quantizer: d = u_min/(1+delta) = {d:.6g}, q1 >= 1 - delta "
            f"= {1 - delta:.6g}, |q2| = |u| < d",
        )
    if isinstance(q, UniformQuantizer):
        s = q.step
        # Q = s round(u/s): 0 for |u| < s/2; above, Q/u is smallest just below
        # 3s/2 (Q = s), so q1 >= 2/3.
        return (
            s / 2.0,
            2.0 / 3.0,
            s / 2.0,
            f"uniform quantizer: d = step/2 = {s / 2:.6g}, q1 >= 2/3 (just below 3 step/2), "
            "|q2| = |u| < step/2",
        )
    raise InvalidParameterError(
        f"invalid parameter `quantizer`: no proof constants for {type(q).__name__}",
        name="quantizer",
    )


def _sine_sup(d: SineDisturbance, L: float) -> tuple[float, str]:
    """sup |F| for F = scale z (offset + sum a_k sin(k omega z t)): as t runs
    over [0, inf) the phase x = omega z t covers every angle for z > 0, so
    sup = |scale| L max_x |f(x)|. max |f| is taken on a grid with the
    Lipschitz remainder added, so the value is an upper bound."""
    a = np.asarray(d.amplitudes, dtype=float)
    if d.omega == 0.0 or a.size == 0:
        fmax = abs(d.offset)
        how = "constant profile"
    else:
        m = 4096 * max(1, a.size)
        x = np.linspace(0.0, 2.0 * math.pi, m, endpoint=False)
        k = np.arange(1, a.size + 1)
        f = d.offset + np.sin(np.outer(x, k)) @ a
        lip = float(np.sum(k * np.abs(a)))
        fmax = float(np.max(np.abs(f))) + lip * math.pi / m
        how = f"max_x |offset + sum a_k sin(k x)| = {fmax:.6g} on {m} points + Lipschitz remainder"
    return abs(d.scale) * L * fmax, how


def _disturbance_sup(sc: Scenario) -> tuple[float, str]:
    dist = sc.disturbance
    if isinstance(dist, NoDisturbance):
        return 0.0, "no disturbance"
    if isinstance(dist, SineDisturbance):
        v, how = _sine_sup(dist, sc.plant.L)
        return v, f"sine series: F_bar = |scale| L max|f| ({how})"
    if isinstance(dist, SeparableDisturbance):
        z = grid(sc.n_nodes, sc.plant.L)
        prof = np.asarray(dist.profile(z) if callable(dist.profile) else dist.profile, float)
        ser = np.asarray(dist.series, dtype=float)
        v = float(np.max(np.abs(prof)) * np.max(np.abs(ser)))
        return v, (
            "separable: max|profile| max|series| at the nodes (linear interpolation keeps "
            "the max; a callable profile is bounded only at the nodes the simulator uses)"
        )
    if isinstance(dist, FieldDisturbance):
        v = float(np.max(np.abs(np.asarray(dist.values, dtype=float))))
        return v, "tabulated field: max |values| (linear interpolation keeps the max)"
    raise InvalidParameterError(
        f"invalid parameter `disturbance`: no bound for {type(dist).__name__}", name="disturbance"
    )


def proof_constants(scenario: Scenario) -> ProofConstants:
    """F_bar, r_bar, q2_bar, e1 = 1/q_min, e2 for the scenario's actuator chain
    and disturbance (see :class:`ProofConstants`)."""
    d, q1_min, q2_bar, how_q = _quantizer_constants(scenario.quantizer)
    dz = scenario.dead_zone
    if dz is None:
        g, r_bar, how_r = 1.0, 0.0, "no dead zone: g = 1, r = 0"
    else:
        g = float(dz.g)
        r_bar = g * max(float(dz.l1), -float(dz.l2), 0.0)
        how_r = (
            f"dead zone: r in {{-g l1, -g v, -g l2}} (eq. 14), r_bar = g max(l1, -l2) = {r_bar:.6g}"
        )
    F_bar, how_f = _disturbance_sup(scenario)
    q_min = g * q1_min
    return ProofConstants(
        g=g,
        d=d,
        q1_min=q1_min,
        q_min=q_min,
        e1=1.0 / q_min,
        q2_bar=q2_bar,
        e2=g * q2_bar,
        r_bar=r_bar,
        F_bar=F_bar,
        derivation=(how_q, how_r, how_f, "e1 = 1/(g q1_min), e2 = g q2_bar"),
    )


# --------------------------------------------------------------- conditions


@dataclass(frozen=True)
class Condition:
    """One inequality of the proof.

    ``value`` is the evaluated left side; ``required`` is "> 0" or "< 1";
    ``margin`` is value - 0 (or 1 - value); ``relative_margin`` divides it by
    the condition's leading positive term (c for zeta_1, beta EI for zeta_2,
    ...), so it reads as the share of that term left over.
    """

    name: str
    equation: str
    expression: str
    value: float
    required: str
    margin: float
    relative_margin: float

    @property
    def passed(self) -> bool:
        return bool(self.margin > 0.0) and math.isfinite(self.margin)


@dataclass(frozen=True)
class _Problem:
    """The scalars the conditions depend on."""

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
    variant: str

    # --- the sigma-dependent parts, vectorised over the last axis of s (7, ...)
    def zetas(self, s: np.ndarray) -> np.ndarray:
        s1, s2, s3, s4, s5, s6, s7 = s
        L, EI, T, c, rho, b = self.L, self.EI, self.T, self.c, self.rho, self.beta
        kt, k, k1 = self.k_theta, self.k, self.k1
        z1 = c - s1 - b * rho - b * c * s4 - b * c * L * s5
        z2 = b * EI - s2 * b * L**4
        with np.errstate(divide="ignore", invalid="ignore"):
            if self.variant == "corrected":
                a = abs(T + k1)
                z3 = b * T - b * c * L**2 / s4 - s6 * a * L
                z4 = k - a / s6 - s7
                z5 = kt * b - b * c * L**2 / s5 - s3 * b * L**3 / 3.0
            else:
                z3 = b * T - b * c * L**2 / s4 - s6 * (T + k1) * L
                z4 = k - (T + k1) / s6 - s7
                z5 = kt * b - b * c * L / s5 + s3 * b * L**2
        return np.array([z1, z2, z3, z4, z5])

    def zeta_rest(self) -> np.ndarray:
        m, e1 = self.mu, self.const.e1
        return np.array([m[1] / (2.0 * e1), m[3] / 2.0, m[5] / 2.0, m[7] / 2.0])

    def rates(self, s: np.ndarray) -> np.ndarray:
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
        m = self.mu
        if self.variant == "corrected":
            return float(min(m[0] * m[1], m[2] * m[3], m[4] * m[5], m[6] * m[7]))
        return float(2.0 * np.min(self.zeta_rest()))

    def epsilon(self, s: np.ndarray) -> np.ndarray:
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
            return fixed + C.e2**2 / s7 + (1.0 / s1 + b / s2 + b / s3) * self.L * C.F_bar**2

    def chi1(self) -> float:
        L, T, rho, b, kt = self.L, self.T, self.rho, self.beta, self.k_theta

        def ratio(num: float, den: float) -> float:
            return num / den if den > 0 else math.inf

        if self.variant == "corrected":
            terms = (1.0 + L, ratio(rho * L**2, T), ratio(rho * L**2, kt))
        else:
            terms = (rho * (1.0 + L), ratio(b * L**2, T), ratio(rho * L, kt))
        return float(b * max(terms))

    def gammas(self) -> tuple[float, float]:
        x = self.chi1()
        return min(1.0 - x, 1.0), max(1.0 + x, 1.0)

    def gamma(self, s: np.ndarray) -> np.ndarray:
        """gamma_3 / gamma_2 (corrected) or gamma_3 / gamma_1 (paper)."""
        g1, g2 = self.gammas()
        g3 = np.minimum(np.min(self.rates(s), axis=0), self.rate_cap())
        return g3 / (g2 if self.variant == "corrected" else g1)

    def bound_factor(self) -> float:
        """alpha_inf^2 = bound_factor * epsilon / gamma (eq. 29)."""
        g1, _ = self.gammas()
        den = self.T * g1 * (1.0 if self.variant == "corrected" else self.beta)
        return 2.0 * self.L / den if den > 0 else math.inf


_EXPR = {
    "corrected": (
        "c - s1 - beta rho - beta c s4 - beta c L s5",
        "beta EI - s2 beta L^4",
        "beta T - beta c L^2/s4 - s6 |T+k1| L",
        "k - |T+k1|/s6 - s7",
        "beta k_theta - beta c L^2/s5 - s3 beta L^3/3",
        "beta max(1+L, rho L^2/T, rho L^2/k_theta)",
    ),
    "paper": (
        "c - s1 - beta rho - beta c s4 - beta c L s5",
        "beta EI - s2 beta L^4",
        "beta T - beta c L^2/s4 - s6 (T+k1) L",
        "k - (T+k1)/s6 - s7",
        "beta k_theta - beta c L/s5 + s3 beta L^2",
        "beta max(rho(1+L), beta L^2/T, rho L/k_theta)",
    ),
}
_EQ = ("(45)", "(46)", "(47)", "(48)", "(49)", "(46)", "(47)", "(48)", "(49)")


def _real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


def _problem(scenario: Scenario, variant: str) -> _Problem:
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a flexquant.Scenario, got {type(scenario).__name__}")
    if variant not in VARIANTS:
        raise InvalidParameterError(
            f"invalid parameter `variant` = {variant!r}: must be one of {', '.join(VARIANTS)}",
            name="variant",
        )
    ctl = scenario.controller
    if not isinstance(ctl, ProposedController):
        raise InvalidParameterError(
            "invalid parameter `controller`: Theorem 1 covers the proposed controller "
            f"(ProposedController), got {type(ctl).__name__}",
            name="controller",
        )
    p = scenario.plant
    vals = {
        "plant.L": p.L,
        "plant.EI": p.EI,
        "plant.I": p.I,
        "plant.rho": p.rho,
        "controller.beta": ctl.beta,
        "controller.w": ctl.w,
        "controller.o2": ctl.o2,
    }
    for name, v in vals.items():
        if not (_real(v) and math.isfinite(v) and v > 0):
            raise InvalidParameterError(
                f"invalid parameter `{name}` = {v!r}: must be finite and > 0", name=name
            )
    others = {
        "plant.T": p.T,
        "plant.c": p.c,
        "controller.k": ctl.k,
        "controller.k_theta": ctl.k_theta,
        "controller.k1": ctl.k1,
    }
    for name, v in others.items():
        if not (_real(v) and math.isfinite(v)):
            raise InvalidParameterError(
                f"invalid parameter `{name}` = {v!r}: must be finite", name=name
            )
    mu = tuple(float(m) for m in ctl.mu)
    if len(mu) != 8 or not all(math.isfinite(m) and m >= 0 for m in mu):
        raise InvalidParameterError(
            f"invalid parameter `controller.mu` = {ctl.mu!r}: needs 8 finite values >= 0",
            name="controller.mu",
        )
    return _Problem(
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
        variant=variant,
    )


# ------------------------------------------------- closed-form feasibility


@dataclass(frozen=True)
class Certifiability:
    """Whether some sigma_1..sigma_7 > 0 satisfies every condition (corrected
    proof), decided in closed form.

    sigma_1, sigma_2, sigma_3, sigma_7 only cost (they can shrink towards 0),
    so the conditions hold for some sigma exactly when

      chi_1 < 1, mu_i > 0, k > 0, k_theta > 0,
      Phi_k = T - (T + k1)^2 L / (beta k) > 0                (zeta_3 with zeta_4)
      Phi_c = c - beta rho - beta c^2 L^2 / Phi_k
                - beta c^2 L^3 / k_theta > 0                  (zeta_1 with zeta_3..5)

    (sigma_4 > c L^2 / Phi_k is what zeta_3 and zeta_4 leave, sigma_5 >
    c L^2 / k_theta what zeta_5 leaves; zeta_1 must afford both).
    """

    certifiable: bool
    limiting: str
    margin: float
    reason: str


def certifiable(scenario: Scenario) -> Certifiability:
    """Closed-form decision of whether the (corrected) proof certifies the
    scenario's gains for some choice of sigma; see :class:`Certifiability`."""
    pr = _problem(scenario, "corrected")
    return _certifiable(pr)


def _certifiable(pr: _Problem) -> Certifiability:
    chi = pr.chi1()
    if not chi < 1.0:
        return Certifiability(
            False,
            "chi_1",
            1.0 - chi,
            f"chi_1 = {chi:.4g} >= 1: Omega_3 is not dominated, gamma_1 <= 0 "
            "(needs beta max(1+L, rho L^2/T, rho L^2/k_theta) < 1)",
        )
    for i, m in enumerate(pr.mu):
        if not m > 0:
            return Certifiability(False, f"mu{i + 1}", m, f"mu{i + 1} = {m:g} must be > 0")
    return _sigma_certifiability(pr)


def _phi_k(pr: _Problem) -> float:
    """Phi_k = T - (T + k1)^2 L / (beta k), what zeta_3 and zeta_4 leave."""
    a = abs(pr.T + pr.k1)
    return pr.T - a * a * pr.L / (pr.beta * pr.k)


def _sigma_certifiability(pr: _Problem) -> Certifiability:
    """The sigma-dependent part of :func:`_certifiable`: whether zeta_1..zeta_5
    can all be made positive."""
    L, T, c, rho, b, k, kt = pr.L, pr.T, pr.c, pr.rho, pr.beta, pr.k, pr.k_theta
    if not k > 0:
        return Certifiability(False, "zeta_4", k, f"zeta_4 needs k > 0 (k = {k:g})")
    if not kt > 0:
        return Certifiability(False, "zeta_5", kt, f"zeta_5 needs k_theta > 0 ({kt:g})")
    phi_k = _phi_k(pr)
    if not phi_k > 0:
        a = abs(T + pr.k1)
        kmin = a * a * L / (b * T) if T > 0 else math.inf
        return Certifiability(
            False,
            "zeta_3",
            phi_k / T if T > 0 else -math.inf,
            f"zeta_3 and zeta_4 cannot both hold: need k > (T+k1)^2 L/(beta T) "
            f"= {kmin:.4g} (k = {k:g})",
        )
    need = b * rho + b * c * c * L * L / phi_k + b * c * c * L**3 / kt
    phi_c = c - need
    if not phi_c > 0:
        return Certifiability(
            False,
            "zeta_1",
            phi_c / c if c > 0 else -math.inf,
            f"zeta_1 cannot hold with zeta_3..zeta_5: the damping c = {c:g} "
            f"must exceed beta rho + beta c^2 L^2/Phi_k + beta c^2 L^3/k_theta "
            f"= {need:.4g} (beta rho alone = {b * rho:.4g})",
        )
    return Certifiability(
        True,
        "zeta_1",
        phi_c / c,
        f"certifiable: Phi_k = {phi_k:.4g} (of T = {T:g}), Phi_c = {phi_c:.4g} (of c = {c:g})",
    )


def _feasible_start(pr: _Problem) -> np.ndarray:
    """A strictly feasible sigma built from the closed-form construction."""
    L, T, c, b, k, kt = pr.L, pr.T, pr.c, pr.beta, pr.k, pr.k_theta
    a = abs(T + pr.k1)
    s4min, s5min = c * L * L / _phi_k(pr), c * L * L / kt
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
    return np.clip(np.array([s1, s2, s3, s4, s5, s6, s7]), SIGMA_MIN, SIGMA_MAX)


# -------------------------------------------------------------- the search


def _search(pr: _Problem, objective: str) -> np.ndarray:
    """sigma maximising gamma ("rate": then the smallest epsilon among the
    sigma within 0.1% of the best gamma) or minimising epsilon/gamma, the
    square of both ultimate bounds ("bound"). Log-sigma variables, SLSQP on
    the epigraph form (variables log sigma and log s, s <= each gamma_3
    candidate), from the closed-form feasible start when there is one."""
    from scipy.optimize import minimize

    cap = pr.rate_cap()
    lo, hi = math.log(SIGMA_MIN), math.log(SIGMA_MAX)
    starts = [np.zeros(7)]
    if pr.variant == "corrected" and _sigma_certifiability(pr).certifiable:
        start = _feasible_start(pr)
        # The start is clipped to the search box; only use it if it is still feasible.
        if np.all(pr.zetas(start) > 0):
            starts.insert(0, np.log(start))
    if not cap > 0:
        # The estimate terms already give no positive rate; choose the sigmas
        # for the other conditions alone, so the report blames the mu.
        cap = math.inf

    def g3(x: np.ndarray) -> float:
        return float(min(np.min(pr.rates(np.exp(x))), cap))

    def maximise_rate(x0: np.ndarray) -> np.ndarray:
        # Phase 1: maximise the smallest rate; s is a scaled epigraph variable.
        ref = max(abs(g3(x0)), 1e-300)
        y0 = np.append(x0, g3(x0) / ref)
        cons = [{"type": "ineq", "fun": lambda y: pr.rates(np.exp(y[:7])) / ref - y[7]}]
        if math.isfinite(cap):
            cons.append({"type": "ineq", "fun": lambda y: cap / ref - y[7]})
        r = minimize(
            lambda y: -y[7],
            y0,
            method="SLSQP",
            constraints=cons,
            bounds=[(lo, hi)] * 7 + [(None, None)],
            options={"maxiter": 500, "ftol": 1e-12},
        )
        x = np.clip(r.x[:7], lo, hi)
        return x if g3(x) >= g3(x0) else x0

    best = max((maximise_rate(x0) for x0 in starts), key=g3)
    g_best = g3(best)
    if not g_best > 0:
        return np.exp(best)

    floor = (1.0 - 1e-3) * g_best if objective == "rate" else 0.0

    def log_eps(x: np.ndarray) -> float:
        return float(np.log(pr.epsilon(np.exp(x))))

    def obj(y: np.ndarray) -> float:
        # "bound": log(epsilon / gamma_3); "rate": log epsilon at gamma_3 >= floor.
        return log_eps(y[:7]) - (y[7] if objective == "bound" else 0.0)

    cap_log = math.log(cap) if math.isfinite(cap) else None
    cons = [{"type": "ineq", "fun": lambda y: pr.rates(np.exp(y[:7])) / np.exp(y[7]) - 1.0}]
    if cap_log is not None:
        cons.append({"type": "ineq", "fun": lambda y: cap_log - y[7]})
    if floor > 0:
        cons.append({"type": "ineq", "fun": lambda y: y[7] - math.log(floor)})
    candidates = [best]
    for x0 in [best, *starts]:
        s0 = g3(x0)
        if not s0 > 0 or s0 < floor:
            continue
        y0 = np.append(x0, math.log(s0) - 1e-9)
        r = minimize(
            obj,
            y0,
            method="SLSQP",
            constraints=cons,
            bounds=[(lo, hi)] * 7 + [(None, cap_log)],
            options={"maxiter": 1000, "ftol": 1e-14},
        )
        candidates.append(np.clip(r.x[:7], lo, hi))

    def score(x: np.ndarray) -> float:
        g = g3(x)
        if not g > 0 or g < floor * (1 - 1e-6) or not np.all(pr.zetas(np.exp(x)) > 0):
            return math.inf
        return log_eps(x) - (math.log(g) if objective == "bound" else 0.0)

    return np.exp(min(candidates, key=score))


# ------------------------------------------------------------------ report


@dataclass(frozen=True)
class StabilityReport:
    """Result of :func:`check`: every condition with its value and margin, the
    rate and offset of dOmega/dt <= -gamma Omega + epsilon, and the bounds.

    alpha_bound, theta_n_bound : ultimate bounds (29), (30) (t -> inf).
    omega0 : Omega(0) for the scenario's initial state and estimates.
    """

    variant: str
    objective: str | None
    sigmas: tuple[float, ...]
    sigmas_searched: bool
    constants: ProofConstants
    conditions: tuple[Condition, ...]
    chi1: float
    gamma1: float
    gamma2: float
    gamma3: float
    gamma: float
    epsilon: float
    alpha_bound: float
    theta_n_bound: float
    omega0: float
    certifiability: Certifiability | None
    notes: tuple[str, ...]
    _bound_factor: float = dataclasses.field(repr=False, default=math.nan)
    _k_theta: float = dataclasses.field(repr=False, default=math.nan)

    @property
    def certified(self) -> bool:
        """Every condition holds, so Theorem 1 applies with these sigmas."""
        return all(c.passed for c in self.conditions) and self.gamma > 0

    @property
    def failed(self) -> list[str]:
        return [c.name for c in self.conditions if not c.passed]

    def condition(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise KeyError(name)

    def omega_bound(self, t: Any) -> np.ndarray:
        """Omega(t) <= (Omega(0) - epsilon/gamma) e^(-gamma t) + epsilon/gamma (eq. 53)."""
        t = np.asarray(t, dtype=float)
        if not self.certified:
            return np.full(t.shape, math.inf)
        ss = self.epsilon / self.gamma
        return (self.omega0 - ss) * np.exp(-self.gamma * t) + ss

    def bounds_at(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """(sup_z |alpha(z, t)|, |theta_n(t)|) guaranteed at time t, from (53)-(57)."""
        om = self.omega_bound(t)
        return np.sqrt(self._bound_factor * om), np.sqrt(2.0 * om / (self._k_theta * self.gamma1))

    def compare(self, result: Any, window_s: float = 2.0) -> dict[str, float]:
        """Simulated max |alpha| and max |theta_n| over the last ``window_s``
        seconds of ``result`` against the bounds guaranteed at those times.
        ``*_factor`` = bound / simulated (> 1: the simulation is inside)."""
        t = np.asarray(result.t)
        if not window_s > 0 or not math.isfinite(window_s):
            raise InvalidParameterError(
                f"invalid parameter `window_s` = {window_s!r}: must be finite and > 0",
                name="window_s",
            )
        sel = t >= t[-1] - window_s
        alpha = np.asarray(result.alpha)
        if alpha.size == 0 or alpha.shape[1] == 0:
            amax = float(np.max(np.abs(np.asarray(result.tip)[sel])))
            what = "tip"
        else:
            amax = float(np.max(np.abs(alpha[sel])))
            what = "profile"
        thmax = float(np.max(np.abs(np.asarray(result.theta_n)[sel])))
        ab, tb = self.bounds_at(t[sel])
        a_lim, t_lim = float(np.min(ab)), float(np.min(tb))
        return {
            "window_s": float(window_s),
            "alpha_max": amax,
            "alpha_from": what,
            "alpha_bound_window": a_lim,
            "alpha_bound_ultimate": self.alpha_bound,
            "alpha_factor": a_lim / amax if amax > 0 else math.inf,
            "theta_n_max": thmax,
            "theta_n_bound_window": t_lim,
            "theta_n_bound_ultimate": self.theta_n_bound,
            "theta_n_factor": t_lim / thmax if thmax > 0 else math.inf,
        }

    def table(self) -> str:
        """The report as a plain-text table."""
        lines = [
            f"Theorem 1 conditions ({self.variant} proof), sigmas "
            + (
                "searched" + (f" ({self.objective})" if self.objective else "")
                if self.sigmas_searched
                else "given"
            )
            + ":",
            "  " + ", ".join(f"s{i + 1} = {s:.4g}" for i, s in enumerate(self.sigmas)),
            f"{'condition':<9} {'eq.':<5} {'value':>12} {'req.':>5} {'rel. margin':>12} "
            f"{'':>4}  expression",
        ]
        for c in self.conditions:
            rel = f"{100 * c.relative_margin:.3g}%" if math.isfinite(c.relative_margin) else "-"
            lines.append(
                f"{c.name:<9} {c.equation:<5} {c.value:>12.5g} {c.required:>5} "
                f"{rel:>12} {'ok' if c.passed else 'FAIL':>4}  {c.expression}"
            )
        C = self.constants
        lines += [
            "",
            f"gamma_1 = {self.gamma1:.5g}, gamma_2 = {self.gamma2:.5g}, "
            f"gamma_3 = {self.gamma3:.5g}, gamma = {self.gamma:.5g} 1/s, "
            f"epsilon = {self.epsilon:.5g}",
            f"Omega(0) = {self.omega0:.5g}; ultimate bounds (29)-(30): "
            f"|alpha| <= {self.alpha_bound:.5g} m, |theta_n| <= {self.theta_n_bound:.5g} rad",
            f"constants: F_bar = {C.F_bar:.5g}, r_bar = {C.r_bar:.5g}, q2_bar = {C.q2_bar:.5g}, "
            f"q_min = {C.q_min:.5g}, e1 = {C.e1:.5g}, e2 = {C.e2:.5g}",
        ]
        lines += [f"  {d}" for d in C.derivation]
        if self.certifiability is not None:
            lines.append(f"closed form: {self.certifiability.reason}")
        lines.append("CERTIFIED" if self.certified else "NOT CERTIFIED: " + ", ".join(self.failed))
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        d = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if not f.name.startswith("_")
        }
        d["conditions"] = [{**dataclasses.asdict(c), "passed": c.passed} for c in self.conditions]
        d["constants"] = dataclasses.asdict(self.constants)
        d["certifiability"] = (
            None if self.certifiability is None else dataclasses.asdict(self.certifiability)
        )
        d["certified"] = self.certified
        return d


def _omega0(sc: Scenario, pr: _Problem) -> float:
    """Omega(0) of (22) for the initial state and initial estimates."""
    ini, ctl, C = sc.initial, sc.controller, pr.const
    th_n = float(ini.theta) - float(sc.theta_d)
    th_dot = float(ini.theta_dot)
    L = pr.L
    if ini.alpha_nodes is None and ini.alpha_dot_nodes is None:
        P = np.polynomial.Polynomial
        a = P(np.asarray(ini.alpha_poly, dtype=float) if len(ini.alpha_poly) else [0.0])
        ad = P(np.asarray(ini.alpha_dot_poly, dtype=float) if len(ini.alpha_dot_poly) else [0.0])
        zpoly = P([0.0, 1.0])
        kd = ad + th_dot * zpoly
        ke = a + th_n * zpoly

        def integ(p: Any) -> float:
            q = p.integ()
            return float(q(L) - q(0.0))

        i_kd2, i_a2dd, i_a1d = integ(kd**2), integ(a.deriv(2) ** 2), integ(a.deriv() ** 2)
        i_cross = integ(kd * ke)
    else:
        z = grid(sc.n_nodes, L)
        nd = ini.to_dict(sc.n_nodes, L)
        a, ad = np.asarray(nd["alpha"]), np.asarray(nd["alpha_dot"])
        a1 = np.gradient(a, z, edge_order=2)
        a2 = np.gradient(a1, z, edge_order=2)
        kd, ke = ad + th_dot * z, a + th_n * z
        i_kd2 = float(np.trapezoid(kd**2, z))
        i_a2dd = float(np.trapezoid(a2**2, z))
        i_a1d = float(np.trapezoid(a1**2, z))
        i_cross = float(np.trapezoid(kd * ke, z))
    om1 = 0.5 * pr.rho * i_kd2 + 0.5 * pr.EI * i_a2dd + 0.5 * pr.T * i_a1d
    u_a = th_dot + pr.beta * th_n
    om2 = 0.5 * pr.I * u_a**2 + 0.5 * pr.k_theta * th_n**2
    om3 = pr.beta * pr.rho * i_cross
    m = pr.mu

    def weighted(err: float, den: float) -> float:
        # err^2 / den; a frozen law (rate mu = 0) with a wrong start is unbounded.
        if err == 0.0:
            return 0.0
        return err * err / den if den > 0 else math.inf

    eta = (
        weighted(ctl.e1_hat0 - C.e1, 2 * m[0] * C.e1)
        + weighted(ctl.i_hat0 - pr.I, 2 * m[2])
        + weighted(ctl.r_hat0 - C.r_bar, 2 * m[4])
        + weighted(ctl.t_hat0 - pr.T, 2 * m[6])
    )
    return float(om1 + om2 + om3 + eta)


def check(
    scenario: Scenario,
    sigmas: Sequence[float] | None = None,
    *,
    variant: str = "corrected",
    objective: str = "bound",
) -> StabilityReport:
    """Evaluates the conditions of Theorem 1 for the scenario's plant and
    proposed-controller gains.

    Parameters
    ----------
    scenario : Scenario
        Its controller must be a :class:`~flexquant.ProposedController`. The
        plant, quantizer, dead zone and disturbance give the proof's constants
        (:func:`proof_constants`), the initial state gives Omega(0).
    sigmas : 7 floats > 0, optional
        The free constants sigma_1..sigma_7 of Young's inequality. ``None``
        searches them (scipy SLSQP; see ``objective``).
    variant : "corrected" or "paper"
        The re-derived proof (default; see the module docstring for each
        correction) or the formulas as printed.
    objective : "bound" or "rate"
        For the search: minimise epsilon/gamma (the square of both ultimate
        bounds; note that maximising gamma alone drives sigma_1, sigma_2,
        sigma_3, sigma_7 towards 0 and epsilon to infinity) or maximise gamma,
        then take the smallest epsilon within 0.1% of that gamma.

    Returns
    -------
    StabilityReport
    """
    pr = _problem(scenario, variant)
    searched = sigmas is None
    if searched:
        if objective not in OBJECTIVES:
            raise InvalidParameterError(
                f"invalid parameter `objective` = {objective!r}: must be one of "
                f"{', '.join(OBJECTIVES)}",
                name="objective",
            )
        s = _search(pr, objective)
    else:
        s = np.asarray(sigmas, dtype=float).ravel()
        if s.size != 7 or not np.all(np.isfinite(s)) or not np.all(s > 0):
            raise InvalidParameterError(
                f"invalid parameter `sigmas` = {sigmas!r}: needs 7 finite values > 0 "
                "(sigma_1..sigma_7)",
                name="sigmas",
            )
    z = pr.zetas(s)
    rest = pr.zeta_rest()
    lead = np.array([pr.c, pr.beta * pr.EI, pr.beta * pr.T, pr.k, pr.beta * pr.k_theta])
    expr = _EXPR[variant]
    conds = []
    for i in range(5):
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = float(z[i] / lead[i]) if lead[i] > 0 else -math.inf
        conds.append(
            Condition(f"zeta_{i + 1}", _EQ[i], expr[i], float(z[i]), "> 0", float(z[i]), rel)
        )
    rest_expr = ("mu2/(2 e1)", "mu4/2", "mu6/2", "mu8/2")
    for j in range(4):
        conds.append(
            Condition(
                f"zeta_{j + 6}",
                _EQ[j + 5],
                rest_expr[j],
                float(rest[j]),
                "> 0",
                float(rest[j]),
                1.0 if rest[j] > 0 else -math.inf,
            )
        )
    chi = pr.chi1()
    conds.append(Condition("chi_1", "(31)", expr[5], chi, "< 1", 1.0 - chi, 1.0 - chi))
    # The adaptation rates weight eta (26); the theorem asks mu_i > 0.
    rate = float(min(pr.mu[0], pr.mu[2], pr.mu[4], pr.mu[6]))
    conds.append(
        Condition("mu_rates", "(26)", "min(mu1, mu3, mu5, mu7)", rate, "> 0", rate,
                  1.0 if rate > 0 else -math.inf)
    )  # fmt: skip
    g1, g2 = pr.gammas()
    g3 = float(min(np.min(pr.rates(s)), pr.rate_cap()))
    gamma = g3 / (g2 if variant == "corrected" else g1)
    eps = float(pr.epsilon(s))
    ok = all(c.passed for c in conds) and gamma > 0
    if ok:
        a_b = math.sqrt(pr.bound_factor() * eps / gamma)
        t_b = math.sqrt(2.0 * eps / (pr.k_theta * g1 * gamma))
    else:
        a_b = t_b = math.inf
    notes = []
    if scenario.ts is not None:
        notes.append(
            f"the controller is sampled (ts = {scenario.ts:g} s, zero-order hold); "
            "Theorem 1 treats it as continuous in time, so the certificate does not "
            "cover the sampled loop"
        )
    if variant == "paper":
        notes.append(
            "printed formulas, with the slips listed in flexquant.stability; "
            "use variant='corrected' for the re-derived proof"
        )
    return StabilityReport(
        variant=variant,
        objective=objective if searched else None,
        sigmas=tuple(float(v) for v in s),
        sigmas_searched=searched,
        constants=pr.const,
        conditions=tuple(conds),
        chi1=chi,
        gamma1=g1,
        gamma2=g2,
        gamma3=g3,
        gamma=gamma,
        epsilon=eps,
        alpha_bound=a_b,
        theta_n_bound=t_b,
        omega0=_omega0(scenario, pr),
        certifiability=_certifiable(pr) if variant == "corrected" else None,
        notes=tuple(notes),
        _bound_factor=pr.bound_factor(),
        _k_theta=pr.k_theta,
    )
