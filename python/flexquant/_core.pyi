"""Typed stub of the Rust extension (crates/fm_py). Configs are the dict forms
produced by the ``to_dict``/``to_core`` methods of :mod:`flexquant.config`."""

from collections.abc import Callable, Sequence
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

__all__ = [
    "COMMAND_UNIT",
    "METRIC_DEFAULTS",
    "MAX_EXPRESSION_DEPTH",
    "MAX_NODES",
    "MIN_NODES",
    "PRESET_FAMILIES",
    "PRESET_METHODS",
    "TABLE1_KEYS",
    "__version__",
    "actuate",
    "check",
    "explicit_dt_max",
    "grid",
    "lti",
    "measured",
    "natural_frequencies",
    "preset",
    "recorded_instants",
    "restated",
    "schema",
    "settling_time",
    "signals",
    "simulate",
    "simulate_batch",
    "simulate_two_link",
    "simulate_two_link_batch",
    "step_metrics",
    "two_link_frequencies",
    "two_link_linear",
    "two_link_metrics",
    "two_link_preset",
    "two_link_reserved",
    "two_link_signals",
    "two_link_trajectory",
    "validate",
    "validate_two_link",
]

__version__: str
TABLE1_KEYS: list[str]
MIN_NODES: int
MAX_NODES: int
#: How deep an expression law may nest (fm_core::control::MAX_EXPRESSION_DEPTH).
MAX_EXPRESSION_DEPTH: int
#: The unit a signal of the core's table has when it is in the run's command unit.
COMMAND_UNIT: str
PRESET_FAMILIES: list[str]
PRESET_METHODS: list[str]
#: fm_core::MetricSettings::DEFAULT: {"settle_band": ..., "steady_window_s": ...}.
#: The ``settle_band`` and ``steady_window_s`` defaults below are these values
#: (the extension's signatures show them as ``...``).
METRIC_DEFAULTS: dict[str, float]

# The shapes of the core's tables (no such classes exist at run time: the
# extension returns plain dicts).
class _FieldEntry(TypedDict):
    name: str
    doc: str
    #: The field's rule: {"rule": "finite" | "nodal" | "one_of" | ..., ...}.
    rule: dict[str, Any]
    allowed: str

class _SchemaEntry(TypedDict):
    slot: str
    kind: str
    doc: str
    fields: list[_FieldEntry]
    default: dict[str, Any]

class _SignalEntry(TypedDict):
    name: str
    unit: str
    doc: str
    shape: str

class _MeasuredEntry(TypedDict):
    name: str
    unit: str
    doc: str
    held: bool

def simulate(
    config: dict[str, Any],
    command: Callable[[tuple[Any, ...], tuple[float, ...]], float] | None = None,
    rates: Callable[[tuple[Any, ...], tuple[float, ...]], Sequence[float]] | None = None,
    states: list[tuple[str, float]] = ...,
    profile: bool = False,
) -> dict[str, Any]: ...
def measured() -> list[_MeasuredEntry]: ...
def natural_frequencies(
    plant: dict[str, float],
    n_nodes: int,
    count: int = 5,
    clamped_hub: bool = False,
    discretization: str | None = None,
) -> npt.NDArray[np.float64]: ...
def explicit_dt_max(
    plant: dict[str, float], n_nodes: int, discretization: str | None = None
) -> float: ...
def actuate(
    config: dict[str, Any], u: npt.NDArray[np.float64], name: str = "u"
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
def schema() -> list[_SchemaEntry]: ...
def check(config: dict[str, Any], ranges: bool = False) -> dict[str, Any]: ...
def validate(config: dict[str, Any]) -> None: ...

_PyJointLaw = tuple[
    Callable[[tuple[Any, ...], tuple[float, ...]], float],
    Callable[[tuple[Any, ...], tuple[float, ...]], Sequence[float]] | None,
    list[tuple[str, float]],
    bool,
]

def simulate_two_link(
    config: dict[str, Any], laws: list[_PyJointLaw | None] | None = None
) -> dict[str, Any]: ...
def validate_two_link(config: dict[str, Any]) -> None: ...
def two_link_preset(method: str) -> dict[str, Any]: ...
def two_link_linear(config: dict[str, Any], theta_2: float) -> dict[str, Any]: ...
def simulate_two_link_batch(
    configs: list[dict[str, Any]],
    settle_band: float = ...,
    steady_window_s: float = ...,
    keep_trajectory: bool = False,
    threads: int | None = None,
) -> list[dict[str, Any]]: ...
def two_link_metrics() -> list[str]: ...
def two_link_reserved() -> list[str]: ...
def two_link_signals() -> list[_SignalEntry]: ...
def two_link_trajectory() -> list[str]: ...
def two_link_frequencies(
    config: dict[str, Any], theta_2: float, locked: bool = True
) -> npt.NDArray[np.float64]: ...
def recorded_instants(config: dict[str, Any]) -> int: ...
def restated(controller: dict[str, Any]) -> dict[str, Any] | None: ...
def grid(n_nodes: int, length: float) -> npt.NDArray[np.float64]: ...
def step_metrics(
    t: npt.NDArray[np.float64],
    theta: npt.NDArray[np.float64],
    tip: npt.NDArray[np.float64],
    theta_d: float,
    settle_band: float = ...,
    steady_window_s: float = ...,
) -> dict[str, float]: ...
def simulate_batch(
    configs: list[dict[str, Any]],
    settle_band: float = ...,
    steady_window_s: float = ...,
    keep_trajectory: bool = False,
    threads: int | None = None,
    engine: str = "dense",
) -> list[dict[str, Any]]: ...
def settling_time(
    t: npt.NDArray[np.float64], y: npt.NDArray[np.float64], target: float, band: float
) -> float: ...
def signals() -> list[_SignalEntry]: ...
def lti(
    config: dict[str, Any],
    outputs: list[str] | None = None,
    profile: npt.NDArray[np.float64] | None = None,
) -> dict[str, Any]: ...
def preset(family: str, method: str) -> dict[str, Any]: ...
