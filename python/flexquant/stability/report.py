"""The report of Theorem 1 for a scenario (:func:`check`) and the closed-form
verdict (:func:`certifiable`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

from ..config import NodalState, PolynomialState, ProposedController, Scenario, grid
from ..errors import invalid
from .constants import ProofConstants
from .feasibility import Certifiability, closed_form
from .problem import Problem, build_problem
from .search import OBJECTIVES, search
from .variants import CORRECTED, Requirement

__all__ = ["BoundComparison", "Condition", "StabilityReport", "certifiable", "check"]


@dataclass(frozen=True)
class Condition:
    """One inequality of the proof.

    Attributes
    ----------
    name : str
        The condition (``"zeta_1"``, ``"chi_1"``, ``"mu_rates"``, ...).
    equation : str
        The paper's equation it comes from (``"(45)"``).
    expression : str
        Its left side as a formula of the symbols.
    value : float
        The evaluated left side.
    required : str
        ``"> 0"`` or ``"< 1"``.
    margin : float
        value - 0 (or 1 - value).
    relative_margin : float
        The margin divided by the condition's leading positive term (c for
        zeta_1, beta EI for zeta_2, ...): the share of that term left over.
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


class BoundComparison(TypedDict):
    """What :meth:`StabilityReport.compare` returns."""

    window_s: float
    alpha_max: float
    #: "profile" (max over the nodes) or "tip" (a run that stored no profile).
    alpha_from: str
    alpha_bound_window: float
    alpha_bound_ultimate: float
    alpha_factor: float
    theta_n_max: float
    theta_n_bound_window: float
    theta_n_bound_ultimate: float
    theta_n_factor: float


@dataclass(frozen=True)
class StabilityReport:
    """Result of :func:`check`: every condition with its value and margin, the
    rate and offset of dOmega/dt <= -gamma Omega + epsilon, and the bounds.

    Attributes
    ----------
    variant : str
        The reading of the proof: ``"corrected"`` or ``"paper"``.
    objective : str or None
        The search's objective, ``None`` when the sigmas were given.
    sigmas : tuple of float
        sigma_1..sigma_7 used.
    sigmas_searched : bool
        Whether they were searched.
    constants : ProofConstants
        The constants of the actuator chain and disturbance.
    conditions : tuple of Condition
        Every condition, in the order of :meth:`table`.
    chi1, gamma1, gamma2, gamma3 : float
        chi_1 of (31) and the gammas of (51).
    gamma : float
        The rate of dOmega/dt <= -gamma Omega + epsilon.
    epsilon : float
        Its offset.
    alpha_bound, theta_n_bound : float
        Ultimate bounds (29), (30) (t -> inf); infinite when not certified.
    omega0 : float
        Omega(0) for the scenario's initial state and estimates.
    certifiability : Certifiability or None
        The closed-form decision, for a variant that has one.
    notes : tuple of str
        Caveats (a sampled controller, the variant's note).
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

    def omega_bound(self, t: Any) -> npt.NDArray[np.float64]:
        """Omega(t) <= (Omega(0) - epsilon/gamma) e^(-gamma t) + epsilon/gamma (eq. 53)."""
        times = np.asarray(t, dtype=float)
        if not self.certified:
            return np.full(times.shape, math.inf)
        ss = self.epsilon / self.gamma
        bound: npt.NDArray[np.float64] = (self.omega0 - ss) * np.exp(-self.gamma * times) + ss
        return bound

    def bounds_at(self, t: Any) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(sup_z |alpha(z, t)|, |theta_n(t)|) guaranteed at time t, from (53)-(57)."""
        om = self.omega_bound(t)
        return np.sqrt(self._bound_factor * om), np.sqrt(2.0 * om / (self._k_theta * self.gamma1))

    def compare(self, result: Any, window_s: float = 2.0) -> BoundComparison:
        """Simulated max |alpha| and max |theta_n| over the last ``window_s``
        seconds of ``result`` against the bounds guaranteed at those times.
        ``*_factor`` = bound / simulated (> 1: the simulation is inside)."""
        t = np.asarray(result.t)
        if not window_s > 0 or not math.isfinite(window_s):
            raise invalid("window_s", repr(window_s), "must be finite and > 0")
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

    def __repr__(self) -> str:
        verdict = "certified" if self.certified else "not certified: " + ", ".join(self.failed)
        return (
            f"<StabilityReport {verdict}; gamma = {self.gamma:.4g} 1/s, |alpha| <= "
            f"{self.alpha_bound:.4g} m, |theta_n| <= {self.theta_n_bound:.4g} rad ({self.variant})>"
        )

    def _repr_html_(self) -> str:
        from ..views import html_table

        rows = []
        for c in self.conditions:
            rel = f"{100 * c.relative_margin:.3g}%" if math.isfinite(c.relative_margin) else "-"
            rows.append(
                (c.name, c.equation, f"{c.value:.5g}", c.required, rel,
                 "ok" if c.passed else "FAIL", c.expression)
            )  # fmt: skip
        rows.append(("gamma", "", f"{self.gamma:.5g}", "> 0", "", "", "decay rate [1/s]"))
        rows.append(("epsilon", "", f"{self.epsilon:.5g}", "", "", "", "offset"))
        rows.append(("|alpha| <=", "(29)", f"{self.alpha_bound:.5g}", "", "", "", "m"))
        rows.append(("|theta_n| <=", "(30)", f"{self.theta_n_bound:.5g}", "", "", "", "rad"))
        header = ("condition", "eq.", "value", "req.", "rel. margin", "", "expression")
        return html_table(repr(self), rows, header)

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


def _omega0(sc: Scenario, pr: Problem) -> float:
    """Omega(0) of (22) for the initial state and initial estimates."""
    ini, ctl, C = sc.initial, sc.controller, pr.const
    # build_problem has refused any other controller; the slot has these two kinds.
    assert isinstance(ctl, ProposedController)
    assert isinstance(ini, PolynomialState | NodalState)
    th_n = float(ini.theta) - float(sc.theta_d)
    th_dot = float(ini.theta_dot)
    L = pr.L
    if isinstance(ini, PolynomialState):
        P = np.polynomial.Polynomial
        a = P(np.asarray(ini.alpha, dtype=float) if len(ini.alpha) else [0.0])
        ad = P(np.asarray(ini.alpha_dot, dtype=float) if len(ini.alpha_dot) else [0.0])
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
        nd = sc.to_core()["initial"]
        a_n, ad_n = np.asarray(nd["alpha"]), np.asarray(nd["alpha_dot"])
        a_n = a_n if a_n.size else np.zeros_like(z)
        ad_n = ad_n if ad_n.size else np.zeros_like(z)
        a1 = np.gradient(a_n, z, edge_order=2)
        a2 = np.gradient(a1, z, edge_order=2)
        kd_n, ke_n = ad_n + th_dot * z, a_n + th_n * z
        i_kd2 = float(np.trapezoid(kd_n**2, z))
        i_a2dd = float(np.trapezoid(a2**2, z))
        i_a1d = float(np.trapezoid(a1**2, z))
        i_cross = float(np.trapezoid(kd_n * ke_n, z))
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
        The re-derived proof (default; see the docstring of flexquant.stability for each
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
    pr = build_problem(scenario, variant)
    searched = sigmas is None
    if searched:
        if objective not in OBJECTIVES:
            raise invalid("objective", repr(objective), f"must be one of {', '.join(OBJECTIVES)}")
        s = search(pr, objective)
    else:
        s = np.asarray(sigmas, dtype=float).ravel()
        if s.size != 7 or not np.all(np.isfinite(s)) or not np.all(s > 0):
            raise invalid("sigmas", repr(sigmas), "needs 7 finite values > 0 (sigma_1..sigma_7)")
    values = pr.with_sigmas(s)
    values.update((req.name, z) for req, z in zip(pr.variant.zetas, pr.zetas(s), strict=True))
    conds = tuple(_condition(req, values) for req in pr.variant.requirements)
    g1, g2 = pr.gammas()
    g3 = float(pr.gamma3(s))
    gamma = float(pr.gamma(s))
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
    if pr.variant.note is not None:
        notes.append(pr.variant.note)
    closed = closed_form(pr.variant)
    return StabilityReport(
        variant=pr.variant.name,
        objective=objective if searched else None,
        sigmas=tuple(float(v) for v in s),
        sigmas_searched=searched,
        constants=pr.const,
        conditions=conds,
        chi1=pr.chi1(),
        gamma1=g1,
        gamma2=g2,
        gamma3=g3,
        gamma=gamma,
        epsilon=eps,
        alpha_bound=a_b,
        theta_n_bound=t_b,
        omega0=_omega0(scenario, pr),
        certifiability=None if closed is None else closed.decide(pr),
        notes=tuple(notes),
        _bound_factor=pr.bound_factor(),
        _k_theta=pr.k_theta,
    )


def _condition(req: Requirement, values: dict[str, Any]) -> Condition:
    """One requirement's line of the report: its value is ``values[req.name]``;
    the relative margin of "> 0" divides it by the formula's leading term."""
    value = float(values[req.name])
    if req.required == "< 1":
        margin = rel = 1.0 - value
    else:
        margin = value
        lead = float(req.formula.lead(values))
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = float(np.float64(value) / lead) if lead > 0 else -math.inf
    return Condition(req.name, req.equation, str(req.formula), value, req.required, margin, rel)


def certifiable(scenario: Scenario) -> Certifiability:
    """Closed-form decision of whether the (corrected) proof certifies the
    scenario's gains for some choice of sigma.

    Parameters
    ----------
    scenario : Scenario
        Its controller must be a :class:`~flexquant.ProposedController`.

    Returns
    -------
    Certifiability

    Examples
    --------
    >>> import flexquant as fq
    >>> fq.stability.certifiable(fq.scenarios.paper("proposed")).certifiable
    True
    """
    pr = build_problem(scenario, CORRECTED.name)
    closed = closed_form(CORRECTED)
    assert closed is not None  # the corrected proof has its closed form
    return closed.decide(pr)
