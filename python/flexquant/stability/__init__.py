"""Theorem 1 of the paper as a tool: are a scenario's gains certified by the
Lyapunov argument, and what bounds does the certificate promise?

The proof (Appendices A-C) bounds the derivative of::

    Omega = Omega_1 + Omega_2 + Omega_3 + eta
    Omega_1 = 1/2 rho Int kappa_t^2 + 1/2 EI Int alpha_zz^2 + 1/2 T Int alpha_z^2
    Omega_2 = 1/2 I u_a^2 + 1/2 k_theta theta_n^2
    Omega_3 = beta rho Int kappa_t (alpha + z theta_n)
    eta     = e1~^2/(2 mu1 e1) + I~^2/(2 mu3) + r~^2/(2 mu5) + T~^2/(2 mu7)

by Young's inequality with free constants sigma_1..sigma_7 > 0, and asks for::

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

Layout
------
``variants``: the corrected and the printed proof, each a :class:`Variant`
whose conditions, rate and bound are :class:`~.formula.Formula` objects (the
printed expression is the one evaluated; ``formula`` reads the notation).
``constants``: the proof's constants from the scenario. ``problem``: the
scenario's scalars and the quantities evaluated from them. ``feasibility``:
the closed form. ``search``: the sigma search. ``report``: :func:`check`,
:func:`certifiable` and :class:`StabilityReport`.
"""

from __future__ import annotations

from .constants import ProofConstants, proof_constants
from .feasibility import SIGMA_MAX, SIGMA_MIN, Certifiability
from .problem import LAMBDA, Problem, build_problem
from .report import Condition, StabilityReport, certifiable, check
from .search import OBJECTIVES
from .variants import CORRECTED, PAPER, VARIANTS, Variant

#: The scalars of a scenario as one variant reads them (used by the tests).
_problem = build_problem

__all__ = [
    "CORRECTED",
    "LAMBDA",
    "OBJECTIVES",
    "PAPER",
    "SIGMA_MAX",
    "SIGMA_MIN",
    "VARIANTS",
    "Certifiability",
    "Condition",
    "Problem",
    "ProofConstants",
    "StabilityReport",
    "Variant",
    "certifiable",
    "check",
    "proof_constants",
]
