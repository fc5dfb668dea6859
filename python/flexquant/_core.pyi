"""Typed stub of the Rust extension (crates/fm_py). Configs are the dict forms
produced by the ``to_dict``/``to_core`` methods of :mod:`flexquant.config`."""

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str
TABLE1_KEYS: list[str]
MAX_NODES: int

def simulate(
    config: dict[str, Any],
    callback: Callable[[float, float, float, float, float, float], float] | None = None,
    reset: Callable[[], None] | None = None,
) -> dict[str, Any]: ...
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
def quantize(config: dict[str, Any], u: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def dead_zone(config: dict[str, Any], v: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
def paper_defaults() -> dict[str, Any]: ...
def step_metrics(
    t: npt.NDArray[np.float64],
    theta: npt.NDArray[np.float64],
    tip: npt.NDArray[np.float64],
    theta_d: float,
    settle_band: float = 0.02,
    steady_window_s: float = 1.0,
) -> dict[str, float]: ...
def simulate_batch(
    configs: list[dict[str, Any]],
    settle_band: float = 0.02,
    steady_window_s: float = 1.0,
    keep_trajectory: bool = False,
    threads: int | None = None,
) -> list[dict[str, Any]]: ...
def settling_time(
    t: npt.NDArray[np.float64], y: npt.NDArray[np.float64], target: float, band: float
) -> float: ...
