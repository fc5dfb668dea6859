"""The search for sigma_1..sigma_7: SLSQP in log sigma on the epigraph form."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from .feasibility import SIGMA_MAX, SIGMA_MIN, closed_form

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["OBJECTIVES", "search"]

OBJECTIVES = ("bound", "rate")


def search(pr: Problem, objective: str) -> npt.NDArray[np.float64]:
    """sigma maximising gamma ("rate": then the smallest epsilon among the
    sigma within 0.1% of the best gamma) or minimising epsilon/gamma, the
    square of both ultimate bounds ("bound"). Log-sigma variables, SLSQP on
    the epigraph form (variables log sigma and log s, s <= each gamma_3
    candidate), from the closed-form feasible start when there is one."""
    from scipy.optimize import minimize

    cap = pr.rate_cap()
    lo, hi = math.log(SIGMA_MIN), math.log(SIGMA_MAX)
    starts = [np.zeros(7)]
    closed = closed_form(pr.variant)
    if closed is not None and closed.sigmas_exist(pr).certifiable:
        start = closed.feasible_start(pr)
        # The start is clipped to the search box; only use it if it is still feasible.
        if np.all(pr.zetas(start) > 0):
            starts.insert(0, np.log(start))
    if not cap > 0:
        # The estimate terms already give no positive rate; choose the sigmas
        # for the other conditions alone, so the report blames the mu.
        cap = math.inf

    def g3(x: npt.NDArray[np.float64]) -> float:
        return float(min(np.min(pr.rates(np.exp(x))), cap))

    def maximise_rate(x0: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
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

    def log_eps(x: npt.NDArray[np.float64]) -> float:
        return float(np.log(pr.epsilon(np.exp(x))))

    def obj(y: npt.NDArray[np.float64]) -> float:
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

    def score(x: npt.NDArray[np.float64]) -> float:
        g = g3(x)
        if not g > 0 or g < floor * (1 - 1e-6) or not np.all(pr.zetas(np.exp(x)) > 0):
            return math.inf
        return log_eps(x) - (math.log(g) if objective == "bound" else 0.0)

    return np.exp(min(candidates, key=score))
