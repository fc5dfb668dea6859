"""Configuration objects: the plant, the disturbance, the actuator chain, the
controllers, the initial state and the scenario that holds them all.

All are frozen dataclasses. ``to_dict()`` gives the plain form that crosses into
the Rust core (and into TOML); the core validates every value and names the
offending parameter in its error.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

# --------------------------------------------------------------------- plant


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the link, eqs. (1)-(4).

    Parameters
    ----------
    L : float
        Length [m], in [1e-3, 1e3].
    EI : float
        Bending stiffness [N m^2], in [1e-12, 1e12].
    T : float
        Axial tension [N], 0 or in [1e-12, 1e12].
    I : float
        Hub inertia [kg m^2], in [1e-12, 1e12].
    c : float
        Viscous damping on kappa_t [N s/m^2], 0 or in [1e-12, 1e12].
    rho : float
        Linear density [kg/m], in [1e-12, 1e12].
    """

    L: float = 0.419
    EI: float = 0.157
    T: float = 0.01
    I: float = 0.0038  # noqa: E741 - the paper's symbol
    c: float = 0.02
    rho: float = 0.1

    @classmethod
    def paper(cls) -> PlantParams:
        """The values of the paper's Section IV (Quanser manual)."""
        return cls()

    @property
    def rigid_inertia(self) -> float:
        """I + rho L^3 / 3, the inertia of the undeformed arm about the hub."""
        return self.I + self.rho * self.L**3 / 3.0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# --------------------------------------------------------------- disturbance


@dataclass(frozen=True)
class NoDisturbance:
    """F(z, t) = 0."""

    kind: ClassVar[str] = "none"

    def to_dict(self, n_nodes: int | None = None) -> dict[str, Any]:
        return {"kind": "none"}


@dataclass(frozen=True)
class SineDisturbance:
    """F(z, t) = scale * z * (offset + sum_k a_k sin(k omega z t)).

    The defaults are the paper's F(z,t) = [0.6 + sin(pi z t) + sin(2 pi z t)
    + sin(3 pi z t)] z / 100. The sines are evaluated in the core with one
    sin/cos pair per step (node angles by rotation, harmonics by recurrence).
    """

    offset: float = 0.6
    amplitudes: tuple[float, ...] = (1.0, 1.0, 1.0)
    omega: float = math.pi
    scale: float = 0.01
    kind: ClassVar[str] = "sine_series"

    @classmethod
    def paper(cls) -> SineDisturbance:
        return cls()

    def to_dict(self, n_nodes: int | None = None) -> dict[str, Any]:
        return {
            "kind": "sine_series",
            "offset": self.offset,
            "amplitudes": [float(a) for a in self.amplitudes],
            "omega": self.omega,
            "scale": self.scale,
        }


def check_int(name: str, value: Any, lo: int, hi: int) -> int:
    """An integer parameter in [lo, hi] (bools and non-integers refused)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lo <= value <= hi:
        from .errors import InvalidParameterError

        raise InvalidParameterError(
            f"invalid parameter `{name}` = {value!r}: must be an integer in [{lo}, {hi}]",
            name=name,
        )
    return int(value)


def grid(n_nodes: int, L: float) -> np.ndarray:
    """Node coordinates z_i = i L / N, i = 0..N."""
    with np.errstate(all="ignore"):  # a non-finite L is reported by the core as plant.L
        return np.linspace(0.0, L, n_nodes + 1)


def _nodal(values: Any, z: np.ndarray, name: str) -> list[float]:
    """Nodal values from a callable of z or from an array of len(z) values."""
    arr = np.asarray(values(z) if callable(values) else values, dtype=float)
    if arr.shape == ():
        arr = np.full(z.shape, float(arr))
    if arr.shape != z.shape:
        from .errors import InvalidParameterError

        raise InvalidParameterError(
            f"invalid parameter `{name}`: needs {z.size} nodal values (n_nodes + 1), "
            f"got shape {arr.shape}",
            name=name,
        )
    return arr.tolist()


@dataclass(frozen=True)
class SeparableDisturbance:
    """F(z_i, t) = profile(z_i) * s(t), s sampled every ``dt`` from t = 0 and
    linearly interpolated; the series must cover the run.

    ``profile`` is a callable of z (an array) or n_nodes + 1 nodal values.
    """

    profile: Any
    series: Sequence[float]
    dt: float
    kind: ClassVar[str] = "separable"

    def to_dict(self, n_nodes: int | None = None, L: float = 0.419) -> dict[str, Any]:
        if n_nodes is None:
            raise ValueError("a separable disturbance needs the grid (n_nodes) to be written out")
        z = grid(n_nodes, L)
        return {
            "kind": "separable",
            "profile": _nodal(self.profile, z, "disturbance.profile"),
            "dt": float(self.dt),
            "series": np.asarray(self.series, dtype=float).ravel().tolist(),
        }


@dataclass(frozen=True)
class FieldDisturbance:
    """Tabulated F: ``values[k, i]`` = F(z_i, k dt), shape (samples, n_nodes + 1),
    linearly interpolated in time; must cover the run."""

    values: Any
    dt: float
    kind: ClassVar[str] = "field"

    def to_dict(self, n_nodes: int | None = None, L: float = 0.419) -> dict[str, Any]:
        v = np.asarray(self.values, dtype=float)
        if v.ndim != 2:
            from .errors import InvalidParameterError

            raise InvalidParameterError(
                "invalid parameter `disturbance.values`: must be 2-D (samples, n_nodes + 1), "
                f"got shape {v.shape}",
                name="disturbance.values",
            )
        return {"kind": "field", "dt": float(self.dt), "values": v.ravel().tolist()}


Disturbance = NoDisturbance | SineDisturbance | SeparableDisturbance | FieldDisturbance

# ------------------------------------------------------------ actuator chain


class _Quantizer:
    """What every quantizer config shares: its dict form and ``apply``."""

    kind: ClassVar[str]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **dataclasses.asdict(self)}

    def apply(self, u: Any) -> np.ndarray:
        """Runs the quantizer over a 1-D sequence (for the hysteresis quantizer
        starting from output 0, its state carried along) in the core."""
        from . import _core

        return _core.quantize(self.to_dict(), _as_1d(u, "u"))


@dataclass(frozen=True)
class _LogLevels(_Quantizer):
    """Levels u_i = eps^(1-i) u_min, sector parameter delta = (1-eps)/(1+eps)."""

    u_min: float = 0.02
    eps: float = 0.5

    @property
    def delta(self) -> float:
        return (1.0 - self.eps) / (1.0 + self.eps)


@dataclass(frozen=True)
class HysteresisQuantizer(_LogLevels):
    """Hysteresis quantizer of eq. (5) (Zhou, Wen & Wang).

    Levels u_i = eps^(1-i) u_min and u_i (1 + delta), delta = (1-eps)/(1+eps),
    sign kept; the output is held while the input is held and switches only when
    |u| crosses a threshold in the direction it moves. A sign reversal passes
    through 0 and enters the new sign's levels from below.

    Parameters
    ----------
    u_min : float
        Dead band of the quantizer, > 0. Not given by the paper; 0.02 chosen here.
    eps : float
        Level ratio, 0 < eps <= 1 - 1e-12. Not given by the paper; 0.5 chosen here
        (delta = 1/3).
    """

    kind: ClassVar[str] = "hysteresis"


@dataclass(frozen=True)
class LogarithmicQuantizer(_LogLevels):
    """Memoryless logarithmic quantizer with the same levels u_i and sector
    |Q(u) - u| <= delta |u| as :class:`HysteresisQuantizer` (0 for
    |u| <= u_min / (1 + delta))."""

    kind: ClassVar[str] = "logarithmic"


@dataclass(frozen=True)
class UniformQuantizer(_Quantizer):
    """Mid-tread uniform quantizer Q(u) = step * round(u / step), |Q(u) - u| <= step/2."""

    step: float = 0.01
    kind: ClassVar[str] = "uniform"


Quantizer = HysteresisQuantizer | LogarithmicQuantizer | UniformQuantizer


def _as_1d(u: Any, name: str) -> np.ndarray:
    arr = np.asarray(u, dtype=float)
    if arr.ndim != 1:
        from .errors import InvalidParameterError

        raise InvalidParameterError(
            f"invalid parameter `{name}`: must be a 1-D sequence, got shape {arr.shape}", name=name
        )
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class DeadZone:
    """Actuator dead zone of eq. (6): D(v) = g (v - l1) above l1, 0 on [l2, l1],
    g (v - l2) below l2. Requires g > 0 and l1 > 0 > l2; with
    ``one_sided=True`` a side may be switched off by a zero width.
    The paper's simulation uses g = 1, l1 = 0.2, l2 = -0.2."""

    g: float = 1.0
    l1: float = 0.2
    l2: float = -0.2
    one_sided: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def apply(self, v: Any) -> np.ndarray:
        """Applies the dead zone elementwise to a 1-D sequence."""
        from . import _core

        return _core.dead_zone(self.to_dict(), _as_1d(v, "v"))


# --------------------------------------------------------------- controllers


@dataclass(frozen=True)
class NoControl:
    """u_d = 0."""

    kind: ClassVar[str] = "none"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "none"}


@dataclass(frozen=True)
class OpenLoop:
    """Open-loop command: a constant, or samples every ``dt`` held (zero-order
    hold) over [k dt, (k+1) dt). A sampled series must cover the run."""

    torque: float | Sequence[float] = 0.0
    dt: float | None = None
    kind: ClassVar[str] = "open_loop"

    def to_dict(self) -> dict[str, Any]:
        if self.dt is None:
            return {
                "kind": "open_loop",
                "torque": {"kind": "constant", "value": float(self.torque)},
            }
        values = np.asarray(self.torque, dtype=float).ravel().tolist()
        return {
            "kind": "open_loop",
            "torque": {"kind": "samples", "dt": float(self.dt), "values": values},
        }


@dataclass(frozen=True)
class PIDController:
    """u = -kp theta_n - kd theta_t - ki Int theta_n (paper Section IV gains)."""

    kp: float = 20.0
    ki: float = 0.01
    kd: float = 5.0
    kind: ClassVar[str] = "pid"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "pid", "kp": self.kp, "ki": self.ki, "kd": self.kd}


@dataclass(frozen=True)
class AdaptiveController:
    """Adaptive baseline of the paper's ref. [32]:
    u = -k u_a - (k1 + T_hat) alpha_L - I_hat beta theta_t - k_theta theta_n,
    T_hat' = a1 alpha_L u_a - a1 a2 T_hat, I_hat' = a3 beta theta_t u_a - a3 a4 I_hat.

    k, k1, beta, k_theta are the paper's; a1..a4 and the initial estimates are
    not given there and are chosen here.
    """

    k: float = 1.8
    k1: float = 0.01
    beta: float = 0.02
    k_theta: float = 4.7
    a1: float = 0.1
    a2: float = 0.1
    a3: float = 0.1
    a4: float = 0.1
    t_hat0: float = 0.0
    i_hat0: float = 0.0
    kind: ClassVar[str] = "adaptive"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "adaptive", **dataclasses.asdict(self)}


@dataclass(frozen=True)
class ProposedController:
    """Adaptive robust quantized control, eqs. (16)-(21).

    n = k u_a + I_hat beta theta_t + T_hat alpha_L + k1 alpha_L + k_theta theta_n
        + tanh(u_a / o2) r_hat,
    u_d = -e1_hat^2 n^2 u_a / (|e1_hat n u_a| + w),
    with the four leakage laws (18)-(21) for e1_hat, I_hat, r_hat, T_hat
    (rates mu1, mu3, mu5, mu7; leakages mu2, mu4, mu6, mu8).

    k, k_theta, beta, k1, o2, w are the paper's. mu1..mu8 and the initial
    estimates are not given by the paper; the defaults here are chosen (see
    REPRODUCTION.md for how and how sensitive the results are to them).
    """

    k: float = 10.0
    k_theta: float = 90.0
    beta: float = 0.18
    k1: float = 0.1
    o2: float = 0.01
    w: float = 0.01
    mu: tuple[float, float, float, float, float, float, float, float] = (
        1.0, 0.01, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1,
    )  # fmt: skip
    e1_hat0: float = 1.0
    i_hat0: float = 0.0
    r_hat0: float = 0.0
    t_hat0: float = 0.0
    kind: ClassVar[str] = "proposed"

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["mu"] = [float(m) for m in self.mu]
        return {"kind": "proposed", **d}


@dataclass(frozen=True)
class PythonController:
    """A control law written in Python, for prototyping without recompiling.

    ``law(m)`` is called once per control update with a :class:`Measurement`
    and returns u_d (a float). ``reset()``, if given, is called before a run.
    Each call re-acquires the GIL and costs microseconds, so such a run is
    tens of times slower than a built-in controller; it cannot run in
    parallel sweeps.
    """

    law: Callable[[Any], float]
    reset: Callable[[], None] | None = None
    kind: ClassVar[str] = "python"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "none"}


Controller = (
    NoControl
    | OpenLoop
    | PIDController
    | AdaptiveController
    | ProposedController
    | PythonController
)

# ------------------------------------------------------------- initial state


@dataclass(frozen=True)
class InitialState:
    """Initial state of the link.

    The deflection and its rate are polynomials in z, lowest order first
    (``alpha_poly=(0, 0, 0.5)`` is the paper's alpha(z, 0) = 0.5 z^2), unless
    nodal values are given: ``alpha_nodes`` / ``alpha_dot_nodes`` take exactly
    n_nodes + 1 values at z_0..z_N, or a callable of z (an array). Node 0 is the
    clamp and must be 0.
    """

    alpha_poly: tuple[float, ...] = (0.0, 0.0, 0.5)
    alpha_dot_poly: tuple[float, ...] = ()
    theta: float = 0.0
    theta_dot: float = 0.0
    alpha_nodes: Any = None
    alpha_dot_nodes: Any = None

    @classmethod
    def paper(cls) -> InitialState:
        return cls()

    @classmethod
    def rest(cls) -> InitialState:
        """Straight and at rest."""
        return cls(alpha_poly=())

    def to_dict(self, n_nodes: int, L: float) -> dict[str, Any]:
        z = grid(n_nodes, L)

        def nodal(poly: Any, nodes: Any, name: str) -> list[float]:
            if nodes is not None:
                return _nodal(nodes, z, name)
            coeffs = np.asarray(poly, dtype=float).ravel()
            if coeffs.size == 0:
                return [0.0] * z.size
            with np.errstate(all="ignore"):
                # Horner, highest order first (np.polyval; numpy.polynomial
                # would cost its import, milliseconds, on the first run).
                return np.polyval(coeffs[::-1], z).tolist()

        def slopes(poly: Any, nodes: Any, name: str) -> list[float] | None:
            # Exact nodal slopes of a polynomial (Hermite elements use them);
            # for nodal data the core estimates them by differences.
            if nodes is not None:
                return None
            coeffs = np.asarray(poly, dtype=float).ravel()
            if coeffs.size < 2:
                return [0.0] * z.size
            if coeffs[1] != 0.0:
                from .errors import InvalidParameterError

                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {tuple(coeffs)}: the linear coefficient must "
                    "be 0, the link is clamped to the hub (alpha_z(0) = 0)",
                    name=name,
                )
            with np.errstate(all="ignore"):
                d = coeffs[1:] * np.arange(1, coeffs.size)
                return np.polyval(d[::-1], z).tolist()

        return {
            "alpha": nodal(self.alpha_poly, self.alpha_nodes, "initial.alpha_nodes"),
            "alpha_dot": nodal(
                self.alpha_dot_poly, self.alpha_dot_nodes, "initial.alpha_dot_nodes"
            ),
            "theta": float(self.theta),
            "theta_dot": float(self.theta_dot),
            "alpha_z": slopes(self.alpha_poly, self.alpha_nodes, "initial.alpha_poly"),
            "alpha_dot_z": slopes(
                self.alpha_dot_poly, self.alpha_dot_nodes, "initial.alpha_dot_poly"
            ),
        }


# ------------------------------------------------------------------ scenario

#: Spatial discretisations of the core (fm_core::beam::Discretization).
DISCRETIZATIONS = ("finite_difference", "hermite")
#: Default accuracy settings; see README "Accuracy of the defaults".
DEFAULT_N_NODES = 16
DEFAULT_DT = 1e-4
DEFAULT_DISCRETIZATION = "hermite"
#: Largest grid the core accepts (fm_core::beam, checked before nodal arrays are built).
MAX_NODES = 1_000_000


@dataclass(frozen=True)
class Scenario:
    """One complete run: plant, grid, step, horizon, disturbance, controller,
    actuator chain and recording. Change fields with :meth:`replace`.

    Parameters
    ----------
    n_nodes : int
        Grid intervals N >= 4; nodes z_i = i L / N, i = 0..N.
    discretization : "hermite" or "finite_difference"
        Hermite cubic elements (default; fourth order, two unknowns per node)
        or second-order finite differences (one unknown per node).
    dt : float
        Plant step [s], > 0.
    t_end : float
        Horizon [s], >= 0. The run takes ceil(t_end / dt) steps.
    scheme : "implicit", "explicit" or "exponential"
        Trapezoidal rule (unconditionally stable, banded, O(N) per step),
        central differences (dt must be below 2 / omega_max), or exact
        integration of the linear plant over each step for the held torque
        (matrix exponential; no time-step error in the plant, dense and
        O(N^2) per step, at most 128 beam unknowns: 64 Hermite elements).
    stride : int
        Record every ``stride`` steps (and the last), >= 1.
    theta_d : float
        Desired hub angle [rad].
    ts : float or None
        Control period of a digital controller, a multiple of dt: the command
        is computed from the state at each period and held (zero-order hold).
        None is the continuous-time loop of the paper: the built-in
        controllers are then closed implicitly over every plant step (the
        torque of a step is solved together with the state it produces), so
        the stiff proposed law neither chatters nor limits the step. A
        Python callback controller is sampled every step instead, and so are
        no control and open-loop torques (exact for them).
    quantizer, dead_zone : optional
        Stages of the actuator chain; None leaves a stage out.
    energy_balance : bool
        Record the cumulative works of the torque, the damping and the
        disturbance. They are summed with the step-mean velocity, the one in
        the trapezoidal rule's discrete energy identity: with the implicit
        scheme E(t) - E(0) equals their sum to rounding; with the explicit
        and exponential schemes they are a quadrature of the works with an
        error of the order of the step (2% of E(0) at dt = 1 ms for the
        exponential scheme).
    """

    plant: PlantParams = field(default_factory=PlantParams)
    n_nodes: int = DEFAULT_N_NODES
    dt: float = DEFAULT_DT
    t_end: float = 10.0
    scheme: Literal["implicit", "explicit", "exponential"] = "implicit"
    discretization: Literal["finite_difference", "hermite"] = DEFAULT_DISCRETIZATION
    stride: int = 10
    initial: InitialState = field(default_factory=InitialState)
    disturbance: Disturbance = field(default_factory=SineDisturbance)
    controller: Controller = field(default_factory=NoControl)
    quantizer: Quantizer | None = None
    dead_zone: DeadZone | None = None
    theta_d: float = 0.0
    ts: float | None = None
    energy_balance: bool = False
    store_profile: bool = True
    max_output_bytes: int = 2 * 2**30
    name: str = ""

    def replace(self, **changes: Any) -> Scenario:
        """A copy with fields changed (``plant=...``, ``controller=...``, ...)."""
        return dataclasses.replace(self, **changes)

    def set(self, path: str, value: Any) -> Scenario:
        """A copy with the field at a dotted path changed: ``sc.set("controller.kp", 25)``."""
        from .serialize import set_path

        return set_path(self, path, value)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain dict (the TOML layout); see :mod:`flexquant.serialize`."""
        from .serialize import scenario_to_dict

        return scenario_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Scenario:
        from .serialize import scenario_from_dict

        return scenario_from_dict(d)

    def save(self, path: Any) -> None:
        """Writes the scenario to a TOML file."""
        from .serialize import save_toml

        save_toml(self, path)

    @classmethod
    def load(cls, path: Any) -> Scenario:
        """Reads a scenario from a TOML file."""
        from .serialize import load_toml

        return load_toml(path)

    def to_core(self) -> dict[str, Any]:
        """The dict the Rust core deserialises (see fm_core::SimConfig)."""
        n = check_int("n_nodes", self.n_nodes, 4, MAX_NODES)
        dist = self.disturbance
        if isinstance(dist, SeparableDisturbance | FieldDisturbance):
            dist_d = dist.to_dict(self.n_nodes, self.plant.L)
        else:
            dist_d = dist.to_dict()
        return {
            "plant": self.plant.to_dict(),
            "n_nodes": int(n),
            "dt": self.dt,
            "t_end": self.t_end,
            "scheme": self.scheme,
            "discretization": self.discretization,
            "stride": self.stride,
            "initial": self.initial.to_dict(self.n_nodes, self.plant.L),
            "disturbance": dist_d,
            "controller": self.controller.to_dict(),
            "actuator": {
                "quantizer": None if self.quantizer is None else self.quantizer.to_dict(),
                "dead_zone": None if self.dead_zone is None else self.dead_zone.to_dict(),
            },
            "theta_d": self.theta_d,
            "ts": self.ts,
            "energy_balance": self.energy_balance,
            "store_profile": self.store_profile,
            "max_output_bytes": self.max_output_bytes,
        }
