"""Table I metrics of a hub-angle step response and its tip deflection.

The paper does not define its settling band or its steady-state window; the
choices here are explicit arguments with documented defaults:

- overshoot: 100 (max theta - theta_d) / |theta_d| if theta exceeds theta_d
  (0 when it never does; the paper prints "N/A" for that case);
- settling ("accommodation") time: the first recorded instant after which
  |theta - theta_d| stays within ``settle_band`` |theta_d| (default 2%);
  NaN when the response has not settled by the end of the run;
- steady-state error: mean |theta - theta_d| over the last ``steady_window_s``
  seconds (default 1 s);
- tip max: max |alpha(L, t)|; tip peak-to-peak: max - min of alpha(L, t);
- tip steady: max |alpha(L, t)| over the steady window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: Keys of the Table I columns, in the paper's order.
TABLE1_KEYS = (
    "overshoot_pct",
    "settling_time_s",
    "steady_state_error_rad",
    "tip_max_m",
    "tip_peak_to_peak_m",
    "tip_steady_m",
)


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float) -> float:
    """First time after which |y - target| <= band |target| holds to the end; NaN if never."""
    tol = band * abs(target) if target != 0 else band
    outside = np.flatnonzero(np.abs(y - target) > tol)
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return math.nan
    return float(t[last + 1])


def step_metrics(
    t: np.ndarray,
    theta: np.ndarray,
    tip: np.ndarray,
    theta_d: float,
    *,
    settle_band: float = 0.02,
    steady_window_s: float = 1.0,
) -> dict[str, Any]:
    """Table I metrics of raw signals (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    tip = np.asarray(tip, dtype=float)
    if not (0.0 < settle_band < 1.0):
        raise ValueError(f"settle_band must lie in (0, 1), got {settle_band}")
    if not (steady_window_s > 0.0):
        raise ValueError(f"steady_window_s must be > 0, got {steady_window_s}")
    if t.size < 2:
        raise ValueError("metrics need at least two recorded instants")
    steady = t >= t[-1] - steady_window_s
    err = theta - theta_d
    if theta_d != 0:
        excess = (theta.max() - theta_d) if theta_d > 0 else (theta_d - theta.min())
        overshoot = max(0.0, 100.0 * excess / abs(theta_d))
    else:
        overshoot = math.nan
    return {
        "overshoot_pct": float(overshoot),
        "settling_time_s": settling_time(t, theta, theta_d, settle_band),
        "steady_state_error_rad": float(np.mean(np.abs(err[steady]))),
        "tip_max_m": float(np.max(np.abs(tip))),
        "tip_peak_to_peak_m": float(tip.max() - tip.min()),
        "tip_steady_m": float(np.max(np.abs(tip[steady]))),
        "settle_band": settle_band,
        "steady_window_s": steady_window_s,
    }


def table1_metrics(result: Any, **kwargs: Any) -> dict[str, Any]:
    """Table I metrics of a :class:`~flexquant.SimResult` (keyword arguments as
    in :func:`step_metrics`)."""
    return step_metrics(result.t, result.theta, result.tip, result.scenario.theta_d, **kwargs)
