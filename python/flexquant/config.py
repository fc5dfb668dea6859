"""Configuration objects: the plant, the initial state, the disturbance, the
actuator chain, the controllers and the scenario that holds them all.

Each class is a typed mirror of one component of the Rust core's schema
(:mod:`flexquant.schema`): its fields, defaults (``CORE``), allowed values
and the "Parameters" section of its docstring come from the core, which
checks every value when the object is built. All are frozen dataclasses;
``to_dict()`` gives the layout of a TOML file and of the core.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar, Literal, cast

import numpy as np
import numpy.typing as npt

from . import _core
from .errors import invalid
from .schema import CATALOG, CORE, MIGRATIONS, Component, choices, from_dict, set_path, short

# ------------------------------------------------------------------ plant


class PlantParams(Component, slot="plant", kind=""):
    """Physical parameters of the link, eqs. (1)-(4); the defaults are the
    paper's Section IV (Quanser manual)."""

    L: float = CORE
    EI: float = CORE
    T: float = CORE
    I: float = CORE  # noqa: E741 - the paper's symbol
    c: float = CORE
    rho: float = CORE
    damping: Literal["absolute", "structural"] = CORE

    @classmethod
    def paper(cls) -> PlantParams:
        """The values of the paper's Section IV (Quanser manual)."""
        return cls()

    @property
    def rigid_inertia(self) -> float:
        """I + rho L^3 / 3, the inertia of the undeformed arm about the hub."""
        return self.I + self.rho * self.L**3 / 3.0


def grid(n_nodes: int, L: float) -> npt.NDArray[np.float64]:
    """Node coordinates z_i = i L / N, i = 0..N (the core's grid)."""
    return _core.grid(n_nodes, L)


# ----------------------------------------------------------- initial state


class InitialCondition(Component, slot="initial"):
    """Base of the initial states: :class:`PolynomialState` or :class:`NodalState`."""


class PolynomialState(InitialCondition, kind="polynomial"):
    """Deflection and its rate as polynomials in z, lowest order first; the
    default is the paper's alpha(z, 0) = 0.5 z^2 at rest."""

    alpha: tuple[float, ...] = CORE
    alpha_dot: tuple[float, ...] = CORE
    theta: float = CORE
    theta_dot: float = CORE


class NodalState(InitialCondition, kind="nodal"):
    """Deflection and its rate at the nodes z_0..z_N. ``alpha`` and
    ``alpha_dot`` may also be callables of z (an array), evaluated on the
    scenario's grid."""

    alpha: Any = CORE
    alpha_dot: Any = CORE
    theta: float = CORE
    theta_dot: float = CORE
    alpha_z: Any = CORE
    alpha_dot_z: Any = CORE


class InitialState:
    """The initial state in the earlier form: ``InitialState(alpha_poly=...,
    alpha_dot_poly=..., theta=..., theta_dot=..., alpha_nodes=...,
    alpha_dot_nodes=...)`` gives a :class:`PolynomialState`, or a
    :class:`NodalState` when nodal values are given (a polynomial beside them
    is then evaluated at the nodes).

    Parameters
    ----------
    alpha_poly : sequence of float, optional
        Coefficients c_0, c_1, ... of the deflection alpha(z, 0) = sum c_k z^k
        [m]; the default 0.5 z^2 is the paper's initial shape.
    alpha_dot_poly : sequence of float, optional
        The same for the deflection rate [m/s]; empty: at rest.
    theta : float, optional
        Initial hub angle [rad].
    theta_dot : float, optional
        Initial hub rate [rad/s].
    alpha_nodes : optional
        Nodal values of the deflection, or a function of z, in place of
        ``alpha_poly`` (as :class:`NodalState` takes them).
    alpha_dot_nodes : optional
        The same for the deflection rate.
    """

    def __new__(  # type: ignore[misc]
        cls,
        alpha_poly: Sequence[float] = (0.0, 0.0, 0.5),
        alpha_dot_poly: Sequence[float] = (),
        theta: float = 0.0,
        theta_dot: float = 0.0,
        alpha_nodes: Any = None,
        alpha_dot_nodes: Any = None,
    ) -> InitialCondition:
        if alpha_nodes is None and alpha_dot_nodes is None:
            # Any sequence is accepted; the core's check stores it as a tuple.
            return PolynomialState(
                alpha=cast(tuple[float, ...], alpha_poly),
                alpha_dot=cast(tuple[float, ...], alpha_dot_poly),
                theta=theta,
                theta_dot=theta_dot,
            )

        def at_nodes(poly: Sequence[float]) -> Any:
            # No coefficients: the nodal form's empty list, a straight (or
            # resting) link, which can be written to a file.
            c = np.asarray(poly, dtype=float)[::-1]
            return (lambda z: np.polyval(c, z)) if c.size else ()

        return NodalState(
            alpha=alpha_nodes if alpha_nodes is not None else at_nodes(alpha_poly),
            alpha_dot=alpha_dot_nodes if alpha_dot_nodes is not None else at_nodes(alpha_dot_poly),
            theta=theta,
            theta_dot=theta_dot,
        )

    #: The keys of this earlier form, as files of that layout have them.
    KEYS: ClassVar[frozenset[str]] = frozenset(
        {"alpha_poly", "alpha_dot_poly", "theta", "theta_dot", "alpha_nodes", "alpha_dot_nodes"}
    )

    @staticmethod
    def from_legacy(d: Mapping[str, Any]) -> Any:
        """A table of the earlier layout (``alpha_poly``, ``alpha_nodes``, ...,
        no ``kind``) as the state it stood for; any other table unchanged."""
        legacy = {"alpha_poly", "alpha_dot_poly", "alpha_nodes", "alpha_dot_nodes"}
        if "kind" in d or not legacy & set(d):
            return d
        unknown = sorted(set(d) - InitialState.KEYS)
        if unknown:
            raise invalid(
                f"initial.{unknown[0]}",
                "(given)",
                f"is not a known field (known: {', '.join(sorted(InitialState.KEYS))})",
            )
        return InitialState(**d)

    @staticmethod
    def paper() -> PolynomialState:
        """The paper's alpha(z, 0) = 0.5 z^2, at rest."""
        return PolynomialState()

    @staticmethod
    def rest() -> PolynomialState:
        """Straight and at rest."""
        return PolynomialState(alpha=())


MIGRATIONS["initial"] = InitialState.from_legacy

# ------------------------------------------------------------ disturbance


class Disturbance(Component, slot="disturbance"):
    """Base of the distributed disturbances F(z, t)."""


class NoDisturbance(Disturbance, kind="none"):
    """F(z, t) = 0."""


class SineDisturbance(Disturbance, kind="sine_series"):
    offset: float = CORE
    amplitudes: tuple[float, ...] = CORE
    omega: float = CORE
    scale: float = CORE

    @classmethod
    def paper(cls) -> SineDisturbance:
        return cls()


class SeparableDisturbance(Disturbance, kind="separable"):
    """``profile`` may also be a callable of z (an array), evaluated on the
    scenario's grid."""

    profile: Any = CORE
    series: tuple[float, ...] = CORE
    dt: float = CORE


class FieldDisturbance(Disturbance, kind="field"):
    """``values`` has shape (samples, n_nodes + 1)."""

    values: Any = CORE
    dt: float = CORE


# --------------------------------------------------------- actuator chain


def _as_1d(u: Any, name: str) -> npt.NDArray[np.float64]:
    arr = np.asarray(u, dtype=float)
    if arr.ndim != 1:
        raise invalid(name, f"(shape {arr.shape})", "must be a 1-D sequence")
    return np.ascontiguousarray(arr)


class Quantizer(Component, slot="quantizer"):
    """Base of the quantizers."""

    def apply(self, u: Any) -> npt.NDArray[np.float64]:
        """Runs the quantizer over a 1-D sequence in the core (for the
        hysteresis quantizer starting from output 0, its state carried along)."""
        return _core.actuate({"quantizer": self.to_dict()}, _as_1d(u, "u"))[0]


class _LogLevels:
    """Levels u_i = eps^(1-i) u_min, sector parameter delta = (1-eps)/(1+eps)."""

    eps: float

    @property
    def delta(self) -> float:
        return (1.0 - self.eps) / (1.0 + self.eps)


class HysteresisQuantizer(_LogLevels, Quantizer, kind="hysteresis"):
    u_min: float = CORE
    eps: float = CORE


class LogarithmicQuantizer(_LogLevels, Quantizer, kind="logarithmic"):
    u_min: float = CORE
    eps: float = CORE


class UniformQuantizer(Quantizer, kind="uniform"):
    step: float = CORE


class DeadZone(Component, slot="dead_zone", kind=""):
    g: float = CORE
    l1: float = CORE
    l2: float = CORE
    one_sided: bool = CORE

    def apply(self, v: Any) -> npt.NDArray[np.float64]:
        """Applies the dead zone elementwise to a 1-D sequence."""
        return _core.actuate({"dead_zone": self.to_dict()}, _as_1d(v, "v"), "v")[1]


class Saturation(Component, slot="saturation", kind=""):
    lo: float = CORE
    hi: float = CORE


class Drive(Component, slot="drive"):
    """Base of the drive stages: from the dead zone's output to the hub torque."""


class DirectDrive(Drive, kind="direct"):
    pass


class GainDrive(Drive, kind="gain"):
    k: float = CORE


class MotorDrive(Drive, kind="motor"):
    rm: float = CORE
    kt: float = CORE
    km: float = CORE
    kg: float = CORE
    eta_g: float = CORE
    eta_m: float = CORE
    beq: float = CORE
    amp_gain: float = CORE
    v_max: float = CORE
    i_max: float = CORE
    tau_c: float = CORE


class Sensors(Component, slot="sensors"):
    """Base of the sensors a digital loop reads."""


def _sensors_of_a_single_kind(d: Mapping[str, Any]) -> Mapping[str, Any]:
    """A sensors table of the layout before sensors had kinds: the rig's."""
    return d if "kind" in d else {"kind": EncoderGauge.kind, **d}


class EncoderGauge(Sensors, kind="encoder_gauge"):
    encoder_counts: int = CORE
    gauge_rad_per_volt: float = CORE
    gauge_range: float = CORE
    gauge_bits: int = CORE
    gauge_noise: float = CORE
    seed: int | None = CORE
    rate_cutoff: float = CORE
    rate_damping: float = CORE


MIGRATIONS["sensors"] = _sensors_of_a_single_kind

# ------------------------------------------------------------ controllers


class Controller(Component, slot="controller"):
    """Base of the controllers."""

    def restated(self) -> ExpressionController | None:
        """The same law as an :class:`ExpressionController`, where the core
        has one (the paper's PID, adaptive and proposed laws): a starting
        point for a variant of a built-in law. It runs as the built-in does,
        to the implicit solve's tolerance. None for other kinds."""
        d = _core.restated(self.to_dict())
        return None if d is None else from_dict("controller", d)


class NoControl(Controller, kind="none"):
    """u_d = 0."""


class OpenLoop(Controller, kind="open_loop"):
    torque: float | tuple[float, ...] = CORE
    dt: float | None = CORE


class PIDController(Controller, kind="pid"):
    kp: float = CORE
    ki: float = CORE
    kd: float = CORE


class AdaptiveController(Controller, kind="adaptive"):
    k: float = CORE
    k1: float = CORE
    beta: float = CORE
    k_theta: float = CORE
    a1: float = CORE
    a2: float = CORE
    a3: float = CORE
    a4: float = CORE
    t_hat0: float = CORE
    i_hat0: float = CORE


class ProposedController(Controller, kind="proposed"):
    k: float = CORE
    k_theta: float = CORE
    beta: float = CORE
    k1: float = CORE
    o2: float = CORE
    w: float = CORE
    mu: tuple[float, float, float, float, float, float, float, float] = CORE
    e1_hat0: float = CORE
    i_hat0: float = CORE
    r_hat0: float = CORE
    t_hat0: float = CORE


class LinearController(Controller, kind="linear"):
    """A linear state-space law on named measured signals y:
    u_d = c x + d y with x' = a x + b y (continuous) or
    x_{k+1} = a x_k + b y_k (discrete, ``period`` = the scenario's ``ts``).

    ``inputs`` names y: signals of the core's measurement table
    (:data:`flexquant.MEASURED`) or ``theta_d``. In the continuous-time
    loop (``ts=None``) it is closed implicitly like the built-in laws, its
    state advanced exactly under zero-order hold after each step; in a
    sampled loop it is evaluated every ``ts`` and held. It runs in the core
    (sweeps in parallel, on Dask, saved to TOML). Build one from a design
    with :meth:`from_system` (python-control or SciPy systems, or
    (A, B, C, D)) or a static gain with :meth:`gain`.
    """

    inputs: tuple[str, ...] = CORE
    a: tuple[tuple[float, ...], ...] = CORE
    b: tuple[tuple[float, ...], ...] = CORE
    c: tuple[float, ...] = CORE
    d: tuple[float, ...] = CORE
    x0: tuple[float, ...] = CORE
    period: float | None = CORE

    @classmethod
    def gain(cls, k: Any, inputs: Sequence[str]) -> LinearController:
        """The static law u_d = k . y (one gain per input)."""
        row = np.asarray(k, dtype=float).reshape(-1)
        return cls(inputs=tuple(inputs), d=tuple(row.tolist())).validate()

    @classmethod
    def from_system(cls, system: Any, inputs: Sequence[str], *, x0: Any = None) -> LinearController:
        """The law of a linear system with one output (u_d) and one input
        per name in ``inputs``: a python-control ``StateSpace`` or
        ``TransferFunction``, a SciPy ``StateSpace``/``TransferFunction``
        (``lti`` or ``dlti``), or a tuple (A, B, C, D). A discrete system
        keeps its sample period as ``period``, which must then be the
        scenario's ``ts``; one of unspecified period (python-control
        ``dt=True``) is refused."""
        a, b, c, d, dt = _state_space(system)
        n = a.shape[0]
        if c.shape[0] != 1 or d.shape[0] != 1:
            raise invalid(
                "system", f"({c.shape[0]} outputs)", "must have one output, the command u_d"
            )
        if b.shape[1] != len(inputs) or d.shape[1] != len(inputs):
            raise invalid(
                "controller.inputs",
                repr(tuple(inputs)),
                f"must name one signal per input of the system ({d.shape[1]})",
            )
        if dt is True:
            raise invalid("controller.period", "True", "a discrete system needs its sample period")
        return cls(
            inputs=tuple(inputs),
            a=tuple(tuple(r) for r in a.tolist()),
            b=tuple(tuple(r) for r in b.reshape(n, -1).tolist()),
            c=tuple(c.reshape(-1).tolist()),
            d=tuple(d.reshape(-1).tolist()),
            x0=() if x0 is None else tuple(np.asarray(x0, dtype=float).reshape(-1).tolist()),
            period=float(dt) if dt else None,
        ).validate()


def _state_space(system: Any) -> tuple[Any, Any, Any, Any, float | bool | None]:
    """(A, B, C, D, dt) of a linear system; dt 0 or None for continuous time."""
    if isinstance(system, tuple | list) and len(system) == 4:
        mats = [np.atleast_2d(np.asarray(m, dtype=float)) for m in system]
        a, b, c, d = mats
        if a.size == 0:
            a = np.zeros((0, 0))
        n = a.shape[0]
        if a.shape != (n, n):
            raise invalid("system", f"(A of shape {a.shape})", "A must be square")
        b = b.reshape(n, -1) if n else np.zeros((0, d.shape[1]))
        c = c.reshape(-1, n) if n else np.zeros((d.shape[0], 0))
        return a, b, c, d, None
    module = type(system).__module__.split(".")[0]
    if module == "control":
        import control

        ss = control.ss(system)
        return (
            np.asarray(ss.A, dtype=float),
            np.asarray(ss.B, dtype=float),
            np.asarray(ss.C, dtype=float),
            np.asarray(ss.D, dtype=float),
            ss.dt,
        )
    if module == "scipy":
        ss = system.to_ss()
        dt = getattr(system, "dt", None)
        return (
            np.atleast_2d(ss.A),
            np.atleast_2d(ss.B),
            np.atleast_2d(ss.C),
            np.atleast_2d(ss.D),
            dt,
        )
    raise invalid(
        "system",
        type(system).__name__,
        "must be a python-control or SciPy linear system, or a tuple (A, B, C, D)",
    )


class ExpressionController(Controller, kind="expression"):
    """A control law written as expressions, compiled once in the core and
    run there at the built-in laws' speed, closed like them, stored in TOML
    and run in sweeps (rayon, Dask) like any other controller.

    ``command`` is u_d; ``params`` are named constants; ``defs`` named
    sub-expressions (in any order); ``states`` map a name to
    ``(rate, initial)`` (or ``{"rate": ..., "initial": ...}``), the rate an
    expression of dx/dt. The expressions read the signals of
    :data:`flexquant.MEASURED` (and ``t``, ``theta_d``) by name, with
    ``+ - * / ^``, abs, sign, min, max, sqrt, exp, log, tanh, sin, cos,
    sat (clip to [-1, 1]), clip(x, lo, hi) and ``pi``. The states advance as
    a :class:`PythonController`'s do, each rate's slope by its own state
    differentiated exactly. An unknown name, a syntax error, a division
    by a constant 0 or a law that nests deeper than
    ``flexquant._core.MAX_EXPRESSION_DEPTH`` levels (each operator of a
    chain, sign, call and parenthesis, with the definitions written out: a
    sum of 1,000 terms is 999 levels, the same terms grouped by tens about
    100) is refused when the controller is built, naming the expression's
    path and the column of the error::

        ExpressionController(
            command="-kp*theta_n - kd*theta_dot - ki*integral",
            params={"kp": 20.0, "ki": 0.01, "kd": 5.0},
            defs={"theta_n": "theta - theta_d"},
            states={"integral": ("theta_n", 0.0)},
        )
    """

    command: str = CORE
    params: Mapping[str, float] = CORE
    defs: Mapping[str, str] = CORE
    states: Mapping[str, Any] = CORE

    def __post_init__(self) -> None:
        super().__post_init__()
        self.validate()  # compiles the law: a bad expression is refused here


def _accepts(fn: Any, n: int) -> bool:
    """Whether ``fn`` can be called with ``n`` positional arguments (True
    when its signature cannot be read, as for some built-ins)."""
    import inspect

    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return True
    try:
        sig.bind(*range(n))
    except TypeError:
        return False
    return True


@dataclasses.dataclass(frozen=True)
class PythonController(Controller):
    """A control law written in Python, closed like the built-in laws.

    ``law(m)`` returns the command u_d (a float) for a
    :class:`~flexquant.Measurement` ``m``; with ``states`` (an ordered map
    of name to initial value) it is ``law(m, x)``, ``x`` the tuple of the
    states, and ``rates(m, x)`` returns their time derivatives, a sequence
    of floats in the same order. Both must be pure: with ``ts=None`` the
    core evaluates ``law`` at trial states to close each step implicitly,
    as it does the built-in laws, and advances the states itself (the
    exponential Euler rule on each state's own rate: exact for leakage laws
    ``x' = a s - c x``, as the built-ins' adaptive laws; ARCHITECTURE.md).
    With ``ts`` set the law is sampled once per control period. Each state
    is recorded under its name (``res.outputs["x"]``, or ``res.x``).

    With ``profile=True`` the measurement's ``alpha`` is the deflection
    profile alpha(z_0..z_N) at the same state (a numpy array; shifted with
    the trial torque like every other signal), at the cost of building it
    at each call.

    ``reset()``, if given, is called once before each run (for a law that
    keeps its own state with ``ts`` set).

    Cost, measured on the paper's PID preset with the integral as a state
    (benches/README.md, ``python benches/sweep_throughput.py --laws``): each
    call re-acquires the GIL and builds the measurement, a few microseconds;
    closed implicitly a step evaluates the law about five times (5.2
    counted on the PID preset), so a run or a sweep sample costs about 6
    times a built-in controller's (4.5 times in a sweep with 2
    processes). With ``ts``
    set the law is called once per period. A law made of expressions
    (:class:`ExpressionController`) runs in 1.0-1.6 times the built-ins'
    time and can be saved. A Python law cannot be written to a file; sweeps
    run it in this process or in worker processes
    (``flexquant.sweep(..., processes=n)``, or on Dask with ``client=``).

    Parameters
    ----------
    law : callable
        ``law(m)``, or ``law(m, x)`` with states: the command u_d (a float)
        for the :class:`~flexquant.Measurement` ``m`` and the states ``x``.
    rates : callable, optional
        ``rates(m, x)``: the states' time derivatives, in the order of
        ``states``; given exactly when there are states.
    states : mapping of str to float, optional
        The law's own states, name to initial value, in order.
    profile : bool, optional
        Whether ``m.alpha`` carries the deflection profile.
    reset : callable, optional
        Called with no arguments once before each run.
    """

    law: Callable[..., float]
    rates: Callable[..., Sequence[float]] | None = dataclasses.field(default=None, kw_only=True)
    states: Mapping[str, float] | None = dataclasses.field(default=None, kw_only=True)
    profile: bool = dataclasses.field(default=False, kw_only=True)
    reset: Callable[[], None] | None = dataclasses.field(default=None, kw_only=True)
    kind: ClassVar[str | None] = "python"

    def __post_init__(self) -> None:
        if not callable(self.law):
            raise invalid("controller.law", repr(self.law), "must be a callable")
        if self.reset is not None and not callable(self.reset):
            raise invalid("controller.reset", repr(self.reset), "must be a callable or None")
        if not isinstance(self.profile, bool | np.bool_):
            raise invalid("controller.profile", repr(self.profile), "must be True or False")
        if self.rates is not None and not callable(self.rates):
            raise invalid("controller.rates", repr(self.rates), "must be a callable or None")
        states = self.states or {}
        if not isinstance(states, Mapping):
            raise invalid(
                "controller.states", short(states), "must be a mapping of name to initial value"
            )
        for name, x0 in states.items():
            if not (isinstance(name, str) and name.isidentifier()):
                raise invalid("controller.states", repr(name), "names must be identifiers")
            if isinstance(x0, bool) or not isinstance(x0, (int, float, np.integer, np.floating)):
                raise invalid(f"controller.states.{name}", repr(x0), "must be a real number")
            if not np.isfinite(x0):
                raise invalid(f"controller.states.{name}", repr(x0), "must be finite")
        if bool(states) != (self.rates is not None):
            raise invalid(
                "controller.rates",
                repr(self.rates),
                "must be given exactly when the law has states",
            )
        # Called as law(m) or, with states, law(m, x) and rates(m, x): a
        # function that cannot take those arguments is refused here, not at
        # the first step of a run.
        takes = "(m, x)" if states else "(m)"
        for name, fn in (("law", self.law), ("rates", self.rates)):
            if fn is not None and not _accepts(fn, 2 if states else 1):
                raise invalid(
                    f"controller.{name}",
                    repr(fn),
                    f"must take the arguments {takes}: the measurement"
                    + (" and the tuple of the states" if states else ""),
                )
        if self.reset is not None and not _accepts(self.reset, 0):
            raise invalid("controller.reset", repr(self.reset), "must take no argument")

    def restated(self) -> None:
        """A Python law has no restatement in the core."""
        return None

    def initial_states(self) -> list[tuple[str, float]]:
        """The states as (name, initial value) pairs, in order."""
        return [(n, float(x)) for n, x in (self.states or {}).items()]

    def to_dict(self, resolve: Callable[[str, Any], Any] | None = None) -> dict[str, Any]:
        if resolve is None:
            raise invalid(
                "controller",
                "PythonController",
                "a Python law cannot be written to a file (an ExpressionController can)",
            )
        return {"kind": "none"}  # the law runs through the callback, not the core's config


# --------------------------------------------------------------- scenario

#: Spatial discretisations of the core, in its words.
DISCRETIZATIONS: tuple[str, ...] = choices("", "", "discretization")
#: The core's default grid, step and discretisation (docs/user_guide/model.md, "How it is
#: computed, and how accurately").
_SCENARIO_DEFAULTS = CATALOG[("", "")]["default"]
DEFAULT_N_NODES: int = _SCENARIO_DEFAULTS["n_nodes"]
DEFAULT_DT: float = _SCENARIO_DEFAULTS["dt"]
DEFAULT_DISCRETIZATION: str = _SCENARIO_DEFAULTS["discretization"]
#: Largest grid the core accepts.
MAX_NODES: int = _core.MAX_NODES


def check_int(name: str, value: Any, lo: int, hi: int) -> int:
    """An integer argument in [lo, hi] (bools and non-integers refused)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        raise invalid(name, repr(value), f"must be an integer in [{lo}, {hi}]")
    return int(value)


class Scenario(Component, kind=""):
    """One complete run: plant, grid, step, horizon, initial state,
    disturbance, controller, actuator chain and recording. Change fields with
    :meth:`replace` or :meth:`set`.

    ``ts=None`` is the continuous-time loop of the paper: the built-in
    controllers are then closed implicitly over every plant step (the torque
    of a step is solved together with the state it produces), so the stiff
    proposed law neither chatters nor limits the step. A Python callback
    controller is sampled every step instead, and so are no control and
    open-loop torques (exact for them). With ``energy_balance`` the works are
    summed with the step-mean velocity, the one in the trapezoidal rule's
    discrete energy identity: with the implicit scheme E(t) - E(0) equals
    their sum to rounding; with the explicit and exponential schemes they are
    a quadrature of the works with an error of the order of the step.
    """

    plant: PlantParams = CORE
    n_nodes: int = CORE
    dt: float = CORE
    t_end: float = CORE
    scheme: Literal["implicit", "explicit", "exponential"] = CORE
    discretization: Literal["finite_difference", "hermite"] = CORE
    stride: int = CORE
    initial: InitialCondition = CORE
    disturbance: Disturbance = CORE
    controller: Controller = CORE
    command_gain: float = CORE
    chain: tuple[str, ...] = CORE
    saturation: Saturation | None = CORE
    quantizer: Quantizer | None = CORE
    dead_zone: DeadZone | None = CORE
    drive: Drive = CORE
    sensors: Sensors | None = CORE
    theta_d: float = CORE
    ts: float | None = CORE
    energy_balance: bool = CORE
    store_profile: bool = CORE
    max_output_bytes: int = CORE
    name: str = CORE

    def validate(self) -> Scenario:
        """Checks the whole scenario as a run would before it starts: every
        field's allowed values, the initial state on the grid, the step
        count, ``ts``, an open-loop series' coverage and the output budget;
        returns self."""
        if isinstance(self.controller, PythonController):
            self.replace(controller=NoControl()).validate()
        else:
            _core.validate(self.to_core())
        return self

    def set(self, path: str, value: Any) -> Scenario:
        """A copy with the field at a dotted path changed:
        ``sc.set("controller.kp", 25)``, ``sc.set("controller.mu.3", 0.2)``."""
        return set_path(self, path, value)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        """Inverse of :meth:`to_dict`; unknown fields and kinds raise. Read
        as a file is: ``schema_version`` (at most :data:`SCHEMA_VERSION`; a
        file without one is of the earlier layouts), ``theta_d_deg`` in
        place of ``theta_d`` (degrees), ``"none"`` for a removed stage
        (``quantizer = "none"``, ``dead_zone = "none"``). A dict of the
        layout before the initial state had kinds (``initial`` with
        ``alpha_poly``, ...) is read as the :class:`InitialState` it was."""
        # The one kind of the top-level slot "" is Scenario.
        return cast(Scenario, from_dict("", _file_layout(d)))

    def _rows(self) -> list[tuple[str, str, str]]:
        """(dotted path, value, doc) of every setting, for the notebook view."""
        rows: list[tuple[str, str, str]] = []

        def walk(prefix: str, slot: str, d: Mapping[str, Any]) -> None:
            kind = str(d.get("kind", "")) if slot else ""
            docs = field_docs(slot, kind)
            for k, v in d.items():
                path = f"{prefix}{k}"
                if isinstance(v, Mapping):
                    walk(f"{path}.", k, v)
                else:
                    rows.append((path, short(v), docs.get(k, "")))

        ctl = self.controller
        d = self.replace(controller=NoControl()).to_dict(lambda p, v: "(function of z)")
        d["controller"] = (
            {"kind": f"python ({short(ctl.law)})"}
            if isinstance(ctl, PythonController)
            else ctl.to_dict()
        )
        for slot, default in _SCENARIO_DEFAULTS.items():
            if slot in Component.registry and default is None and getattr(self, slot) is None:
                d[slot] = NONE_STAGE
        walk("", "", d)
        return rows

    def __repr__(self) -> str:
        # The whole loop in its order: sensors, law, the chain's stages as
        # `chain` lists them, the drive.
        stages = [] if self.sensors is None else [type(self.sensors).__name__]
        stages.append(type(self.controller).__name__)
        for slot in self.chain:
            stage = getattr(self, slot)
            if stage is not None:
                stages.append(type(stage).__name__)
        if "drive" not in self.chain:
            stages.append(type(self.drive).__name__)
        loop = "continuous loop" if self.ts is None else f"ts = {self.ts:g} s"
        return (
            f"<Scenario {self.name or 'unnamed'}: {' -> '.join(stages)}, theta_d = "
            f"{self.theta_d:.4g} rad, t_end = {self.t_end:g} s, dt = {self.dt:g} s, {loop}, "
            f"{self.n_nodes} intervals ({self.discretization}, {self.scheme})>"
        )

    def _repr_html_(self) -> str:
        from .views import html_table

        return html_table(repr(self), self._rows(), ("setting", "value", "meaning [unit]"))

    def to_toml(self) -> str:
        """The scenario as the text of a TOML file: ``schema_version`` first,
        each setting after a comment with its meaning and unit (the core's
        field docs), removed stages written as ``"none"``, ``ts`` absent
        (the continuous-time loop) said in a comment."""
        d = self.to_dict()
        for slot, default in _SCENARIO_DEFAULTS.items():
            if slot in Component.registry and default is None and getattr(self, slot) is None:
                d[slot] = NONE_STAGE
        return _commented({"schema_version": SCHEMA_VERSION, **d}, self.ts is None)

    def save(self, path: str | Path) -> None:
        """Writes the scenario to a TOML file (:meth:`to_toml`), atomically:
        a reader of ``path`` sees the previous file or the new one, never a
        part (:func:`flexquant.files.atomic_write`)."""
        from .files import atomic_write

        text = self.to_toml()
        with atomic_write(path) as fh:
            fh.write(text.encode("utf-8"))

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """Reads a scenario from a TOML file (the layout of :meth:`from_dict`).
        A file that is not UTF-8 TOML or is empty raises
        :class:`~flexquant.errors.ConfigFileError`."""
        from .files import read_toml

        return cls.from_dict(read_toml(path, "scenario"))

    def to_core(self) -> dict[str, Any]:
        """The dict the Rust core runs: :meth:`to_dict` with callables
        (nodal profiles given as functions of z) evaluated on the grid."""
        return self.to_dict(on_grid(grid(self.n_nodes, self.plant.L)))


def on_grid(z: npt.NDArray[np.float64], prefix: str = "") -> Callable[[str, Any], Any]:
    """The resolver of :meth:`Component.to_dict` that evaluates a nodal
    field given as a function of z (or a constant) on the nodes ``z``;
    errors name ``prefix.path``."""

    def resolve(path: str, f: Any) -> Any:
        name = f"{prefix}.{path}" if prefix else path
        arr = np.asarray(f(z) if callable(f) else f)
        if arr.dtype.kind not in "iuf":
            raise invalid(name, f"(values of type {arr.dtype})", "must be real numbers")
        arr = arr.astype(float)
        if arr.shape == ():
            arr = np.full(z.shape, float(arr))
        if arr.shape != z.shape:
            raise invalid(
                name, f"(shape {arr.shape})", f"needs {z.size} nodal values (n_nodes + 1)"
            )
        return arr.tolist()

    return resolve


#: Version of the scenario file layout :meth:`Scenario.to_toml` writes. 1:
#: ``schema_version``, removed stages written as ``"none"``, ``theta_d_deg``
#: accepted. Files without a version are of the layouts before it and load.
SCHEMA_VERSION = 1
#: How a file says that an optional stage (quantizer, dead zone) is removed.
NONE_STAGE = "none"


def versioned(d: Mapping[str, Any]) -> dict[str, Any]:
    """A file's table without its ``schema_version``, after checking that
    this flexquant reads that version (a table without one is of the
    layouts before versions)."""
    d = dict(d)
    if "schema_version" in d:
        v = d.pop("schema_version")
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= SCHEMA_VERSION:
            raise invalid(
                "schema_version",
                repr(v),
                f"this flexquant reads scenario files of schema version 1 to {SCHEMA_VERSION}"
                " (or without one)",
            )
    return d


def _file_layout(d: Any) -> Any:
    """A scenario table as a file may write it, in the layout of
    :meth:`Scenario.to_dict`: the version checked and dropped, degrees and
    removed stages read."""
    if not isinstance(d, Mapping):
        return d
    d = versioned(d)
    if "theta_d_deg" in d:
        deg = d.pop("theta_d_deg")
        if "theta_d" in d:
            raise invalid("theta_d_deg", repr(deg), "give theta_d [rad] or theta_d_deg, not both")
        if isinstance(deg, bool) or not isinstance(deg, int | float):
            raise invalid("theta_d_deg", repr(deg), "must be a number (degrees)")
        d["theta_d"] = float(np.deg2rad(deg))
    for slot, default in _SCENARIO_DEFAULTS.items():
        if slot in Component.registry and isinstance(d.get(slot), str):
            if default is not None or d[slot] != NONE_STAGE:
                names = ", ".join(sorted(Component.registry[slot]))
                allowed = f"a [{slot}] table (kind: {names})"
                if default is None:
                    allowed += f' or "{NONE_STAGE}" (the stage removed)'
                raise invalid(slot, repr(d[slot]), f"must be {allowed}")
            d[slot] = None
    return d


def field_docs(slot: str, kind: str) -> dict[str, str]:
    """Each field's doc (its meaning and unit) of the core's ``slot`` and ``kind``, on one line."""
    entry = CATALOG.get((slot, kind))
    if entry is None:
        return {}
    return {f["name"]: " ".join(f["doc"].split()) for f in entry["fields"]}


def _commented(d: Mapping[str, Any], continuous: bool) -> str:
    """The TOML document of the scenario dict ``d``, each top-level and
    table key preceded by its field's doc (meaning and unit) as a comment."""
    import tomlkit

    doc = tomlkit.document()
    doc.add(
        tomlkit.comment("flexquant scenario. Units are SI (m, s, rad, N, kg) as each comment says.")
    )
    doc.add(
        tomlkit.comment("Load with flexquant.Scenario.load(path) or `flexquant simulate PATH`.")
    )
    docs = field_docs("", "")
    docs["schema_version"] = "Layout of this file (flexquant.config.SCHEMA_VERSION)."
    if "theta_d" in d:
        docs["theta_d"] = (
            docs["theta_d"].rstrip(".")
            + f" (= {np.rad2deg(d['theta_d']):.6g} deg; theta_d_deg = ... may be given instead)."
        )
    for slot, default in _SCENARIO_DEFAULTS.items():
        if default is None and d.get(slot) == NONE_STAGE:
            docs[slot] = f'{docs.get(slot, slot)} "{NONE_STAGE}": the stage is removed.'
    add_commented(doc, d, docs, continuous)
    for name, sub in d.items():
        if not isinstance(sub, Mapping):
            continue
        table = tomlkit.table()
        docs = field_docs(name, str(sub.get("kind", "")))
        kinds = sorted(k for k in Component.registry.get(name, {}) if k)
        if kinds and "kind" not in docs:
            docs["kind"] = f"One of {', '.join(kinds)}."
        add_commented(table, sub, docs, False)
        for key, value in sub.items():
            if isinstance(value, Mapping):
                table.add(key, value)
        doc.add(name, table)
    return tomlkit.dumps(doc)


def add_commented(
    container: Any, d: Mapping[str, Any], docs: Mapping[str, str], continuous: bool
) -> None:
    """The values of ``d`` that are not tables, into ``container``, each after
    its doc as a comment (and, at the top of a continuous-time scenario, a
    comment that ``ts`` is not set, before the name)."""
    import tomlkit

    for key, value in d.items():
        if isinstance(value, Mapping):
            continue
        if key == "name" and continuous:
            container.add(tomlkit.comment("ts is not set: the continuous-time control loop."))
        if docs.get(key):
            container.add(tomlkit.comment(docs[key]))
        container.add(key, value)


__all__ = [
    "SCHEMA_VERSION",
    "AdaptiveController",
    "Controller",
    "DeadZone",
    "DirectDrive",
    "Disturbance",
    "Drive",
    "GainDrive",
    "FieldDisturbance",
    "HysteresisQuantizer",
    "InitialCondition",
    "InitialState",
    "LinearController",
    "LogarithmicQuantizer",
    "MotorDrive",
    "NoControl",
    "NoDisturbance",
    "NodalState",
    "OpenLoop",
    "PIDController",
    "PlantParams",
    "PolynomialState",
    "ProposedController",
    "ExpressionController",
    "PythonController",
    "Quantizer",
    "Saturation",
    "Scenario",
    "Sensors",
    "EncoderGauge",
    "SeparableDisturbance",
    "SineDisturbance",
    "UniformQuantizer",
]
