"""Table I metrics of a hub-angle step response and its tip deflection.

The paper does not define its settling band or its steady-state window; the
choices here are explicit arguments with documented defaults. The angle
metrics are relative to the step s = theta_d - theta(t_0), the initial
error (s = theta_d for the paper's runs, which start at theta = 0); a
regulation run (theta_d = 0) from a nonzero angle is a step of -theta(t_0).
An initial error within ``settle_band`` of the run's largest error
max |theta - theta_d| counts as no step (s = 0: the run starts at its
target, to rounding, and rejects a disturbance):

- overshoot: 100 max(sign(s) (theta - theta_d)) / |s|, how far theta passes
  the target in the step's direction (0 when it never does; the paper prints
  "N/A" for that case); NaN when there is no step (s = 0: a run that starts
  at its target has nothing to overshoot);
- settling ("accommodation") time: the first recorded instant after which
  |theta - theta_d| stays within ``settle_band`` |s| (default 2%); without a
  step, within ``settle_band`` times the largest error of the run,
  max |theta - theta_d|; NaN when the response has not settled by the end of
  the run;
- steady-state error: mean |theta - theta_d| over the last ``steady_window_s``
  seconds (default 1 s);
- tip max: max |alpha(L, t)|; tip peak-to-peak: max - min of alpha(L, t);
- tip steady: max |alpha(L, t)| over the steady window.

The definitions live in the core (``fm_core::metrics``); sweeps use the same.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np

from . import _core
from .errors import invalid

#: Keys of the Table I columns, in the paper's order (defined by fm_core::metrics).
TABLE1_KEYS: tuple[str, ...] = tuple(_core.TABLE1_KEYS)
#: The default metric settings, as the core defines them (``MetricSettings::DEFAULT``).
METRIC_DEFAULTS = MappingProxyType(dict(_core.METRIC_DEFAULTS))
SETTLE_BAND: float = METRIC_DEFAULTS["settle_band"]
STEADY_WINDOW_S: float = METRIC_DEFAULTS["steady_window_s"]


def check_number(name: str, value: Any) -> float:
    """A real number given for a setting (int, float or a numpy scalar; a
    bool or a string is refused, naming the setting, as the core does)."""
    if isinstance(value, bool | np.bool_) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise invalid(name, repr(value), "must be a number")
    return float(value)


def settling_time(t: Any, y: Any, target: float, band: float) -> float:
    """First time after which |y - target| <= band |target| holds to the end;
    NaN if never (computed by fm_core::metrics, as in :func:`step_metrics`)."""
    return _core.settling_time(
        _vector(t), _vector(y), check_number("target", target), check_number("band", band)
    )


def step_metrics(
    t: np.ndarray,
    theta: np.ndarray,
    tip: np.ndarray,
    theta_d: float,
    *,
    settle_band: float = SETTLE_BAND,
    steady_window_s: float = STEADY_WINDOW_S,
) -> dict[str, Any]:
    """Table I metrics of raw signals (see the module docstring).

    Computed by the Rust core (``fm_core::metrics``), the same code the batch
    runner uses; the result carries the settings used. Invalid settings raise
    :class:`~flexquant.errors.InvalidParameterError` naming the setting.
    """
    return _core.step_metrics(
        _vector(t),
        _vector(theta),
        _vector(tip),
        check_number("theta_d", theta_d),
        settle_band=check_number("settle_band", settle_band),
        steady_window_s=check_number("steady_window_s", steady_window_s),
    )


def _vector(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def table1_metrics(result: Any, **kwargs: Any) -> dict[str, Any]:
    """Table I metrics of a :class:`~flexquant.SimResult` (keyword arguments as
    in :func:`step_metrics`)."""
    return step_metrics(result.t, result.theta, result.tip, result.scenario.theta_d, **kwargs)
