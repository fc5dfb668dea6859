"""Preset scenarios: the paper's Section IV simulation and a Quanser-like
digital set-up after its Section V experiment.

Everything the paper states is taken from it: the plant (L = 0.419 m,
EI = 0.157 N m^2, T = 0.01 N, I = 0.0038 kg m^2, c = 0.02, rho = 0.1 kg/m),
alpha(z, 0) = 0.5 z^2 at rest, the disturbance F(z, t), theta_d = 15 deg, the
dead zone g = 1, l1 = 0.2, l2 = -0.2, and each controller's gains. What it
does not state (mu1..mu8, a1..a4, initial estimates, u_min, eps, the step and
the grid) takes the documented defaults of the config classes; see
REPRODUCTION.md for how they were chosen.
"""

from __future__ import annotations

import math

from .config import (
    AdaptiveController,
    DeadZone,
    HysteresisQuantizer,
    NoControl,
    PIDController,
    ProposedController,
    Scenario,
)

METHODS = ("proposed", "pid", "adaptive", "none")

THETA_D = math.radians(15.0)

#: Plant step of the paper presets. They use the exponential scheme, which
#: integrates the linear plant exactly over a step, and the continuous-time
#: loop closed implicitly at every step (``ts=None``), so the step is limited
#: neither by the beam's stiffness nor by the proposed law's boundary layer
#: (a gain of order 1e5 on u_a). At 2 ms the tip trajectory is within 0.53%
#: of max |alpha(L, t)| of the converged one for every method; see
#: REPRODUCTION.md and benches/README.md.
PAPER_DT = 2e-3

#: Recording stride of the paper presets (every step, i.e. every 2 ms).
PAPER_STRIDE = 1

#: Control period of the Quanser-like presets (1 kHz); their plant step is
#: the same, so the digital loop is simulated exactly under zero-order hold.
QUANSER_TS = 1e-3


def _controller(method: str):
    try:
        return {
            "proposed": ProposedController,
            "pid": PIDController,
            "adaptive": AdaptiveController,
            "none": NoControl,
        }[method]()
    except KeyError:
        from .errors import InvalidParameterError

        raise InvalidParameterError(
            f"invalid parameter `method` = {method!r}: one of {', '.join(METHODS)}",
            name="method",
        ) from None


def paper(method: str = "proposed") -> Scenario:
    """The paper's Section IV simulation for ``method`` in
    ``"proposed"``, ``"pid"``, ``"adaptive"``, ``"none"``.

    All three controllers act through the same actuator chain (hysteresis
    quantizer, then the dead zone): the baselines are designed without
    considering these nonlinearities, not simulated without them. Use
    ``.replace(quantizer=None, dead_zone=None)`` for the ideal chain.
    """
    return Scenario(
        controller=_controller(method),
        quantizer=HysteresisQuantizer(),
        dead_zone=DeadZone(g=1.0, l1=0.2, l2=-0.2),
        theta_d=THETA_D,
        t_end=10.0,
        scheme="exponential",
        dt=PAPER_DT,
        stride=PAPER_STRIDE,
        name=f"paper-{method}",
    )


def quanser(method: str = "proposed") -> Scenario:
    """A Quanser-like set-up after the paper's Section V: the dead zone measured
    on the rig (no motion for inputs from -0.2 V to 0.1 V, so l1 = 0.1,
    l2 = -0.2) and 1 kHz digital control (Ts = 1 ms, zero-order hold).

    This is a simulation of the model with the rig's dead zone and sampling,
    not the experiment: motor electrics, amplifier, strain-gauge filtering and
    the rig's true parameters are not modelled, so Table II is not expected
    to be matched.
    """
    return paper(method).replace(
        dead_zone=DeadZone(g=1.0, l1=0.1, l2=-0.2),
        dt=QUANSER_TS,
        ts=QUANSER_TS,
        name=f"quanser-{method}",
    )
