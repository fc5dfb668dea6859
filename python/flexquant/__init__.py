"""flexquant: a flexible manipulator link (Euler-Bernoulli beam on a rotating
hub) under boundary control through a hysteresis quantizer and an unknown
dead zone.

Quick use::

    import flexquant as fq
    res = fq.simulate(fq.scenarios.paper("proposed"))
    print(res.metrics())
"""

from . import errors, plotting, scenarios, schema, stability, sweeps
from .config import (
    AdaptiveController,
    DeadZone,
    DirectDrive,
    FieldDisturbance,
    HysteresisQuantizer,
    InitialState,
    LogarithmicQuantizer,
    NoControl,
    NodalState,
    NoDisturbance,
    OpenLoop,
    PIDController,
    PlantParams,
    PolynomialState,
    ProposedController,
    PythonController,
    Scenario,
    SeparableDisturbance,
    SineDisturbance,
    UniformQuantizer,
)
from .errors import FlexquantError, InvalidParameterError
from .simulate import Measurement, SimResult, explicit_dt_max, natural_frequencies, simulate
from .sweeps import sweep

__version__ = "0.1.0"

__all__ = [
    "AdaptiveController",
    "DeadZone",
    "DirectDrive",
    "FieldDisturbance",
    "FlexquantError",
    "HysteresisQuantizer",
    "InitialState",
    "InvalidParameterError",
    "LogarithmicQuantizer",
    "Measurement",
    "NoControl",
    "NoDisturbance",
    "NodalState",
    "OpenLoop",
    "PIDController",
    "PlantParams",
    "PolynomialState",
    "ProposedController",
    "PythonController",
    "Scenario",
    "SeparableDisturbance",
    "SimResult",
    "SineDisturbance",
    "UniformQuantizer",
    "errors",
    "plotting",
    "scenarios",
    "schema",
    "stability",
    "sweeps",
    "explicit_dt_max",
    "natural_frequencies",
    "simulate",
    "sweep",
]
