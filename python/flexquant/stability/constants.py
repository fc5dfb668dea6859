"""The constants of the proof derived from a scenario: the actuator chain's
q_min, e1, q2_bar, e2, r_bar and the disturbance bound F_bar."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import (
    FieldDisturbance,
    HysteresisQuantizer,
    LogarithmicQuantizer,
    NoDisturbance,
    Scenario,
    SeparableDisturbance,
    SineDisturbance,
    UniformQuantizer,
    grid,
)
from ..errors import invalid


@dataclass(frozen=True)
class ProofConstants:
    """The constants of the proof, derived from the scenario.

    Attributes
    ----------
    g : float
        Dead-zone slope (1 without a dead zone).
    d : float
        Width below which q1 = 1 and q2 = Q(u_d) - u_d (eqs. 12-13).
    q1_min : float
        inf of Q(u)/u over |u| >= d.
    q_min : float
        g q1_min.
    e1 : float
        1/q_min.
    q2_bar : float
        sup |Q(u) - u| over |u| < d.
    e2 : float
        g q2_bar.
    r_bar : float
        sup |r| (eq. 14) = g max(l1, -l2).
    F_bar : float
        sup |F(z, t)| (Assumption 1).
    derivation : tuple of str
        How each constant was obtained, in words.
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
    raise invalid("quantizer", None, f"no proof constants for {type(q).__name__}")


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
    raise invalid("disturbance", None, f"no bound for {type(dist).__name__}")


def proof_constants(scenario: Scenario) -> ProofConstants:
    """F_bar, r_bar, q2_bar, e1 = 1/q_min, e2 for the scenario's actuator chain
    and disturbance.

    Parameters
    ----------
    scenario : Scenario
        Its quantizer, dead zone and disturbance are read.

    Returns
    -------
    ProofConstants
    """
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
