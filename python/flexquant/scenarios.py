"""Preset scenarios: the paper's Section IV simulation and a Quanser-like
digital set-up after its Section V experiment, as the core defines them
(``fm_core::presets``).

Everything the paper states is taken from it: the plant (L = 0.419 m,
EI = 0.157 N m^2, T = 0.01 N, I = 0.0038 kg m^2, c = 0.02, rho = 0.1 kg/m),
alpha(z, 0) = 0.5 z^2 at rest, the disturbance F(z, t), theta_d = 15 deg, the
dead zone g = 1, l1 = 0.2, l2 = -0.2, and each controller's gains. What it
does not state (mu1..mu8, a1..a4, initial estimates, u_min, eps, the step and
the grid) takes the documented defaults of the core; see REPRODUCTION.md for
how they were chosen.

The paper presets use the exponential scheme, which integrates the linear
plant exactly over a step, at dt = 2 ms and the continuous-time loop closed
implicitly at every step (``ts=None``), so the step is limited neither by the
beam's stiffness nor by the proposed law's boundary layer (a gain of order
1e5 on u_a). At 2 ms the tip trajectory is within 0.53% of max |alpha(L, t)|
of the converged one for every method; see REPRODUCTION.md and
benches/README.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from . import _core
from .config import Scenario, versioned
from .schema import CATALOG
from .twolink import TwoLinkScenario

#: The controllers of the presets, in the core's order.
METHODS: tuple[str, ...] = tuple(_core.PRESET_METHODS)
#: The preset families.
FAMILIES: tuple[str, ...] = tuple(_core.PRESET_FAMILIES)
#: The two-link arm's preset family (:func:`two_link`), by name.
TWO_LINK = "two_link"


def preset(family: str, method: str) -> Scenario:
    """The preset ``family`` with ``method``'s controller.

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    method : str
        One of :data:`METHODS`.

    Returns
    -------
    Scenario
    """
    return Scenario.from_dict(_core.preset(family, method))


def named(name: str) -> Scenario | TwoLinkScenario | None:
    """The preset named ``FAMILY-METHOD`` (``"paper-proposed"``,
    ``"rig-pid"``, ...), as the command line and a sweep file name them;
    None when ``name`` names none (:func:`names` says which do).

    Parameters
    ----------
    name : str
        ``FAMILY-METHOD``, FAMILY one of :data:`FAMILIES`, METHOD one of
        :data:`METHODS`.

    Returns
    -------
    Scenario or None
    """
    family, _, method = name.partition("-")
    if family in FAMILIES and method in METHODS:
        return preset(family, method)
    if family == TWO_LINK and method in METHODS:
        return two_link(method)
    return None


def names() -> str:
    """The preset names of :func:`named` in words, for messages."""
    families = ", ".join(f"{f}-METHOD" for f in (*FAMILIES, TWO_LINK))
    return f"{families}; METHOD one of {', '.join(METHODS)}"


def paper(method: str = "proposed") -> Scenario:
    """The paper's Section IV simulation for ``method`` in
    ``"proposed"``, ``"pid"``, ``"adaptive"``, ``"none"``.

    All three controllers act through the same actuator chain (hysteresis
    quantizer, then the dead zone): the baselines are designed without
    considering these nonlinearities, not simulated without them. Use
    ``.replace(quantizer=None, dead_zone=None)`` for the ideal chain.

    Parameters
    ----------
    method : str, optional
        The controller, one of :data:`METHODS`.

    Returns
    -------
    Scenario
    """
    return preset("paper", method)


def quanser(method: str = "proposed") -> Scenario:
    """A Quanser-like set-up after the paper's Section V: the dead zone measured
    on the rig (no motion for inputs from -0.2 V to 0.1 V, so l1 = 0.1,
    l2 = -0.2) and 1 kHz digital control (Ts = 1 ms, zero-order hold).

    This is a simulation of the model with the rig's dead zone and sampling,
    not the experiment: motor electrics, amplifier, strain-gauge filtering and
    the rig's true parameters are not modelled, so Table II is not expected
    to be matched.

    Parameters
    ----------
    method : str, optional
        The controller, one of :data:`METHODS`.

    Returns
    -------
    Scenario
    """
    return preset("quanser", method)


_PAPER = paper("none")
#: Plant step, recording stride and desired angle of the paper presets.
PAPER_DT: float = _PAPER.dt
PAPER_STRIDE: int = _PAPER.stride
THETA_D: float = _PAPER.theta_d
#: Control period (and plant step) of the Quanser-like presets (1 kHz).
QUANSER_TS: float = float(quanser("none").ts or 0.0)


def rig(method: str = "proposed") -> Scenario:
    """A model of the paper's Section V experiment, the Quanser SRV02 with the
    rotary flexible link, for ``method`` (``fm_core::presets::rig``).

    The link from its physical properties (EI set to the measured 2.94 Hz free
    oscillation with the hub held; structural damping, on the deflection
    only, from its measured 0.034 ratio), straight and at rest, no
    disturbance; the SRV02 hub with the flexible-link module (2.28e-3 kg
    m^2); the chain in the rig's order (``chain``): command [V] -> hysteresis
    quantizer (software) -> +-10 V DAC -> the measured dead zone (-0.2 V to
    0.1 V) -> amplifier and DC motor with back-EMF
    (:class:`~flexquant.MotorDrive`); the paper's gains read as N m and
    carried to volts by ``command_gain`` = 1 / 0.1284 V/(N m), each law's rate
    gain lowered to what the 1 kHz loop carries; encoder, strain gauge and
    rate filter (:class:`~flexquant.Sensors`) read at 1 kHz. See
    REPRODUCTION.md for Table II, and :func:`rig_volts` for the other reading
    of the gains.

    Parameters
    ----------
    method : str, optional
        The controller, one of :data:`METHODS`.

    Returns
    -------
    Scenario
    """
    return preset("rig", method)


def rig_volts(method: str = "proposed") -> Scenario:
    """:func:`rig` with the paper's gains read as volts sent to the DAC
    (``command_gain`` = 1): the PID and adaptive gains as printed, the
    proposed law's rate gain k and boundary layer w set to the loop's limit
    in volts (``fm_core::presets::rig_volts``).

    Parameters
    ----------
    method : str, optional
        The controller, one of :data:`METHODS`.

    Returns
    -------
    Scenario
    """
    return preset("rig_volts", method)


def two_link(method: str = "proposed") -> TwoLinkScenario:
    """Two flexible links in series (beyond the paper): De Luca and
    Siciliano's planar arm (IEEE TSMC 1991; L = 0.5 m, rho = 0.2 kg/m,
    EI = 1 N m^2 per link, hubs 0.1 kg m^2, elbow 1 kg, payload 0.1 kg and
    5e-4 kg m^2), moved from rest to 45 and 30 deg by ``method``'s law at
    each joint (``"proposed"``, ``"pid"`` (a PD), ``"adaptive"``,
    ``"none"``), through the paper's quantizer and a +-0.02 N m dead zone
    at each joint, sampled at 1 kHz, for 10 s; the gains and their rule are
    ``fm_core::presets::two_link``'s.

    Parameters
    ----------
    method : str
        The law at both joints, one of :data:`METHODS`.

    Returns
    -------
    TwoLinkScenario
    """
    return TwoLinkScenario.from_dict(_core.two_link_preset(method))


def from_table(d: Mapping[str, Any]) -> Scenario | TwoLinkScenario:
    """The scenario a file's table holds: the two-link arm's when it has a
    field only the arm has (``joints``, ``elbow_mass``, ...), else the
    single link's (:meth:`Scenario.from_dict`, with the file layouts it
    reads).

    Parameters
    ----------
    d : mapping
        The table, as a TOML file gives it.

    Returns
    -------
    Scenario or TwoLinkScenario
    """
    if _ARM_ONLY & set(d):
        return TwoLinkScenario.from_dict(versioned(d))
    return Scenario.from_dict(dict(d))


#: The fields of the two-link arm that the single link does not have: a
#: table with one of them is an arm's.
_ARM_ONLY = {f["name"] for f in CATALOG[("twolink", "")]["fields"]} - {
    f["name"] for f in CATALOG[("", "")]["fields"]
}


def load(path: str | Path) -> Scenario | TwoLinkScenario:
    """The scenario of a TOML file of either kind (:func:`from_table`). A
    file that is not UTF-8 TOML or is empty raises
    :class:`~flexquant.errors.ConfigFileError`.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Scenario or TwoLinkScenario
    """
    from .files import read_toml

    return from_table(read_toml(path, "scenario"))
