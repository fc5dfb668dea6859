"""Running one scenario and the typed result it returns."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from . import _core
from .config import (
    DEFAULT_DISCRETIZATION,
    DEFAULT_N_NODES,
    DISCRETIZATIONS,
    PlantParams,
    PythonController,
    Scenario,
    check_int,
    grid,
)
from .errors import InvalidParameterError


class Measurement(NamedTuple):
    """What a :class:`~flexquant.PythonController` law receives at each update."""

    t: float
    theta: float
    theta_dot: float
    tip: float
    theta_d: float
    ts: float


@dataclass(frozen=True, eq=False)
class SimResult:
    """Recorded trajectory of one run.

    Shape convention: time on axis 0, grid nodes i = 0..N on axis 1. Every
    time series has one entry per recorded instant ``t`` (every ``stride``
    plant steps and the last). ``tau``, ``u_d``, ``v`` and the controller
    signals at instant t are the controller's at the state at t. With a
    control period (``ts`` set) that command is held from t on, until the
    next update. In the continuous-time loop (``ts=None``) it is the command
    of the plant step ending at t, solved together with that step. There,
    when the command sits on a quantizer threshold, ``tau`` lies between the
    chain's two outputs on either side, and ``v`` is the same mixture of the
    two levels (the step mean of a quantizer switching between them); so
    ``tau`` is the mean of D over the two levels, which differs from D(v)
    when they lie on either side of a dead-zone edge.

    Attributes
    ----------
    t : (n_t,) time [s]
    theta, theta_dot : (n_t,) hub angle [rad] and rate [rad/s]
    tip : (n_t,) tip deflection alpha(L, t) [m]
    alpha : (n_t, N+1) deflection profile alpha(z_i, t) [m] (empty columns
        when ``store_profile`` is off)
    z : (N+1,) node coordinates [m]
    energy : (n_t,) total mechanical energy E(t) [J] of the discrete model
    tau : (n_t,) hub torque applied [N m]
    u_d : (n_t,) designed command; ``v`` = Q(u_d), the quantizer output
    u_d_mean, v_mean, tau_mean : (n_t,) means of u_d, v, tau over the plant
        steps of the recording interval ending at t (the values themselves at
        t = 0); a command that chatters at the step rate aliases in the
        instantaneous samples, not in these
    theta_n : (n_t,) theta - theta_d; ``u_a`` = theta_t + beta theta_n (NaN for
        controllers without beta)
    estimates : (n_t, 4) adaptive estimates [e1_hat, I_hat, r_hat, T_hat]
        (NaN where a controller has none)
    work_tau, work_damping, work_disturbance : (n_t,) cumulative work of the
        torque, dissipation c Int kappa_t^2 and disturbance power (only with
        ``energy_balance=True``; else empty)
    scenario : the :class:`Scenario` that produced it
    n_switches : number of control updates at which the quantizer's state
        (its output level) changed
    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    tip: np.ndarray
    alpha: np.ndarray
    z: np.ndarray
    energy: np.ndarray
    tau: np.ndarray
    u_d: np.ndarray
    v: np.ndarray
    u_d_mean: np.ndarray
    v_mean: np.ndarray
    tau_mean: np.ndarray
    theta_n: np.ndarray
    u_a: np.ndarray
    estimates: np.ndarray
    work_tau: np.ndarray
    work_damping: np.ndarray
    work_disturbance: np.ndarray
    n_steps: int
    n_updates: int
    n_switches: int
    ts: float
    scenario: Scenario

    success: bool = True
    message: str = "completed"

    @property
    def kappa(self) -> np.ndarray:
        """Total displacement kappa(z_i, t) = alpha + z theta, shape (n_t, N+1)."""
        return self.alpha + self.z[None, :] * self.theta[:, None]

    @property
    def e1_hat(self) -> np.ndarray:
        return self.estimates[:, 0]

    @property
    def I_hat(self) -> np.ndarray:  # noqa: N802 - the paper's symbol
        return self.estimates[:, 1]

    @property
    def r_hat(self) -> np.ndarray:
        return self.estimates[:, 2]

    @property
    def T_hat(self) -> np.ndarray:  # noqa: N802 - the paper's symbol
        return self.estimates[:, 3]

    def metrics(self, **kwargs: Any) -> dict[str, Any]:
        """Table I metrics; see :func:`flexquant.metrics.table1_metrics`."""
        from .metrics import table1_metrics

        return table1_metrics(self, **kwargs)

    def to_pandas(self) -> Any:
        """The time series as a pandas DataFrame indexed by t (pandas imported lazily)."""
        import pandas as pd

        cols = {
            name: getattr(self, name)
            for name in (
                "theta",
                "theta_dot",
                "tip",
                "energy",
                "tau",
                "u_d",
                "v",
                "theta_n",
                "u_a",
                "u_d_mean",
                "v_mean",
                "tau_mean",
            )  # fmt: skip
        }
        for k, name in enumerate(("e1_hat", "I_hat", "r_hat", "T_hat")):
            cols[name] = self.estimates[:, k]
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def plot(self, ax: Any = None) -> Any:
        """Hub angle and tip deflection against time; returns (fig, axes, lines)."""
        from .plotting import plot_result

        return plot_result(self, ax=ax)


def simulate(scenario: Scenario | None = None, /, **changes: Any) -> SimResult:
    """Runs one scenario in the Rust core and returns its :class:`SimResult`.

    ``simulate()`` runs the default :class:`Scenario` (the paper's plant,
    initial shape and disturbance, no control); keyword arguments change its
    fields, e.g. ``simulate(controller=PIDController(), theta_d=0.26)`` or
    ``simulate(paper_scenario, t_end=2.0)``.

    The run releases the GIL and stops with ``KeyboardInterrupt`` on Ctrl-C.
    Bad parameters raise :class:`~flexquant.errors.InvalidParameterError`
    (a ``ValueError``) naming the parameter; a diverging run raises
    :class:`~flexquant.errors.DivergedError` stating the time.
    """
    sc = scenario if scenario is not None else Scenario()
    if not isinstance(sc, Scenario):
        raise TypeError(f"scenario must be a flexquant.Scenario, got {type(sc).__name__}")
    if changes:
        sc = dataclasses.replace(sc, **changes)
    cfg = sc.to_core()
    ctl = sc.controller
    try:
        if isinstance(ctl, PythonController):
            law = ctl.law

            def callback(
                t: float, th: float, thd: float, tip: float, th_d: float, ts: float
            ) -> float:
                return float(law(Measurement(t, th, thd, tip, th_d, ts)))

            out = _core.simulate(cfg, callback, ctl.reset)
        else:
            out = _core.simulate(cfg)
    except BaseException as exc:
        # A run that stopped early hands back what it recorded as `exc.partial`.
        partial = getattr(exc, "partial", None)
        if isinstance(partial, dict):
            exc.partial = _result(partial, sc, success=False, message=str(exc))
        raise
    return _result(out, sc)


def _result(
    out: dict[str, Any], sc: Scenario, success: bool = True, message: str = "completed"
) -> SimResult:
    z = grid(sc.n_nodes, sc.plant.L)
    arrays = {k: out[k] for k in _ARRAY_FIELDS}
    return SimResult(
        **arrays,
        z=z,
        n_steps=out["n_steps"],
        n_updates=out["n_updates"],
        n_switches=out["n_switches"],
        ts=out["ts"],
        scenario=sc,
        success=success,
        message=message,
    )


_ARRAY_FIELDS = (
    "t", "theta", "theta_dot", "tip", "alpha", "energy", "tau", "u_d", "v", "theta_n", "u_a",
    "u_d_mean", "v_mean", "tau_mean",
    "estimates", "work_tau", "work_damping", "work_disturbance",
)  # fmt: skip


def _per_node(discretization: str) -> int:
    if discretization not in DISCRETIZATIONS:
        raise InvalidParameterError(
            f"invalid parameter `discretization` = {discretization!r}: must be one of "
            f"{', '.join(DISCRETIZATIONS)}",
            name="discretization",
        )
    return 2 if discretization == "hermite" else 1


def natural_frequencies(
    plant: PlantParams | None = None,
    n_nodes: int = DEFAULT_N_NODES,
    count: int = 5,
    clamped_hub: bool = False,
    discretization: str = DEFAULT_DISCRETIZATION,
) -> np.ndarray:
    """First ``count`` flexible-mode angular frequencies [rad/s] of the
    discretised, undamped model on ``n_nodes`` grid intervals, ascending; the
    rigid-body mode of the free hub is excluded. ``clamped_hub=True`` holds
    theta = 0 (a cantilever with tension). ``discretization`` is "hermite"
    (the default of :class:`Scenario`; 2 N unknowns) or "finite_difference"
    (N unknowns). Small grids are solved densely, larger ones by shift-invert
    Lanczos on the banded operators, any ``n_nodes`` up to the core's
    ``MAX_NODES``; on grids above 8192 unknowns ``count`` is limited by the
    Lanczos basis's memory (the error says how far).

    In floating point the assembled operators fix omega_1 only to about
    eps (omega_max / omega_1)^2 relative (the stiffness's condition grows like
    N^4): about 1e-5 at 1000 finite-difference intervals, 1e-4 at 2000."""
    plant = plant if plant is not None else PlantParams()
    per = _per_node(discretization)
    n = check_int("n_nodes", n_nodes, 4, _core.MAX_NODES)
    k = check_int("count", count, 1, per * n)
    return _core.natural_frequencies(plant.to_dict(), n, k, bool(clamped_hub), discretization)


def explicit_dt_max(
    plant: PlantParams | None = None,
    n_nodes: int = DEFAULT_N_NODES,
    discretization: str = DEFAULT_DISCRETIZATION,
) -> float:
    """Largest stable step 2 / omega_max of the explicit scheme on a grid of
    ``n_nodes`` intervals with the given ``discretization``, any grid up to
    the core's ``MAX_NODES``. omega_max comes from Lanczos on the banded
    operators and a certificate (positive pivots of the LDL^T of
    sigma M - K), so the value returned is never above the true limit and
    below it by at most 5e-11 relative. It is the limit of the plant alone: a
    stiff feedback law (large kd) can make the sampled closed loop unstable
    below it."""
    plant = plant if plant is not None else PlantParams()
    _per_node(discretization)
    n = check_int("n_nodes", n_nodes, 4, _core.MAX_NODES)
    return _core.explicit_dt_max(plant.to_dict(), n, discretization)
