"""flexquant: a flexible manipulator link (Euler-Bernoulli beam on a rotating
hub) under boundary control through a hysteresis quantizer and an unknown
dead zone.

Quick use::

    import flexquant as fq
    res = fq.simulate(fq.scenarios.paper("proposed"))
    print(res.metrics())
"""

from . import config, errors, io, linear, plotting, scenarios, schema, stability, sweeps, twolink
from .config import *  # noqa: F403 - every configuration class, listed in config.__all__
from .errors import FlexquantError, InvalidParameterError
from .linear import LTI, lti
from .simulate import (
    MEASURED,
    Measurement,
    SimResult,
    explicit_dt_max,
    natural_frequencies,
    simulate,
)
from .sweeps import sweep
from .twolink import (
    ARM_READS,
    ArmController,
    ArmExpression,
    ArmFeedback,
    ArmLinear,
    Joint,
    TwoLinkResult,
    TwoLinkScenario,
)

__version__ = "0.1.0"

__all__ = [
    "ARM_READS",
    "ArmController",
    "ArmExpression",
    "ArmFeedback",
    "ArmLinear",
    "FlexquantError",
    "InvalidParameterError",
    "Joint",
    "LTI",
    "MEASURED",
    "Measurement",
    "SimResult",
    "TwoLinkResult",
    "TwoLinkScenario",
    "config",
    "linear",
    "errors",
    "io",
    "plotting",
    "scenarios",
    "schema",
    "stability",
    "sweeps",
    "twolink",
    "explicit_dt_max",
    "lti",
    "natural_frequencies",
    "simulate",
    "sweep",
]
__all__ += config.__all__
