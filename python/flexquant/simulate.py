"""Running one scenario and the typed result it returns."""

from __future__ import annotations

import collections
import dataclasses
import os
import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, cast

import numpy as np
import numpy.typing as npt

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
from .errors import InvalidParameterError, invalid
from .io import ANIMATIONS, RESULTS, optional

if TYPE_CHECKING:
    import pandas as pd
    import xarray

    from .plotting import ResultPlot


class MeasuredSignal(NamedTuple):
    """One signal a controller measures, as the core's table
    (``fm_core::control::MEASURED``, ``_core.measured()``) gives it."""

    name: str
    unit: str
    doc: str
    #: Held over the step by the loop (the torque before it), not read off
    #: the state.
    held: bool


#: What every controller measures, in the core's order (after ``t`` and
#: ``theta_d``): the names Python laws, expression laws and linear
#: controllers read.
MEASURED: tuple[MeasuredSignal, ...] = tuple(
    MeasuredSignal(d["name"], d["unit"], d["doc"].strip(), d["held"]) for d in _core.measured()
)

_MEASUREMENT_FIELDS = ("t", "theta_d", *(s.name for s in MEASURED), "ts", "alpha")

#: What a :class:`~flexquant.PythonController` law receives: ``t`` [s],
#: ``theta_d`` [rad], the signals of :data:`MEASURED` and ``ts``, the control
#: period [s] (``dt`` when the loop is closed implicitly) and ``alpha``, the
#: deflection profile alpha(z_0..z_N) [m] for a law built with
#: ``profile=True`` (else None). A named tuple, its fields from the core's table.
Measurement = collections.namedtuple("Measurement", _MEASUREMENT_FIELDS)  # type: ignore[misc]
Measurement.__doc__ = (
    "What a PythonController law receives at a control instant (a named tuple).\n\n"
    "Parameters\n----------\n"
    + "\n".join(
        [
            "t : float\n    Time of the control instant [s].",
            "theta_d : float\n    Desired hub angle [rad].",
            *(f"{s.name} : float\n    {s.doc}" for s in MEASURED),
            "ts : float\n    The control period [s] (dt when the loop is closed implicitly).",
            "alpha : numpy.ndarray or None\n    The deflection profile alpha(z_0..z_N) [m] for"
            " a law built with ``profile=True``, else None.",
        ]
    )
)


class Signal(NamedTuple):
    """One recorded signal: of the plant, as the core's signal table
    (``_core.signals()``) gives it, or declared by a run's controller or
    sensors (:attr:`SimResult.declared`)."""

    name: str
    unit: str
    doc: str
    #: "scalar" (n_t,), "profile" (n_t, N+1), or "energy_balance" (n_t,),
    #: recorded only with ``energy_balance=True``; a declared output is a
    #: scalar.
    shape: str = "scalar"


#: The plant's recorded signals, in the core's order (fm_core::signals::SIGNALS).
SIGNALS: tuple[Signal, ...] = tuple(
    Signal(name=d["name"], unit=d["unit"], doc=d["doc"], shape=d["shape"]) for d in _core.signals()
)

#: The time axis of every signal (the index of :meth:`SimResult.to_pandas`).
_TIME = "t"

#: Key of the scenario's TOML text in a result file's metadata (netCDF attrs,
#: Parquet schema metadata, an entry of the .npz): :meth:`SimResult.run_attrs`.
SCENARIO_KEY = "scenario_toml"

_SHAPE_TEXT = {
    "scalar": "(n_t,)",
    "profile": "(n_t, N+1) or (n_t, 0)",
    "energy_balance": "(n_t,) or (0,)",
}


class _SimResultMethods:
    """What :class:`SimResult` adds to its fields (which come from :data:`SIGNALS`)."""

    #: The recorded signals, from the core's table.
    signals: ClassVar[tuple[Signal, ...]] = SIGNALS

    # Declared for the methods below; the dataclass fields define them.
    command_unit: str
    t: npt.NDArray[np.float64]
    z: npt.NDArray[np.float64]
    theta: npt.NDArray[np.float64]
    tip: npt.NDArray[np.float64]
    alpha: npt.NDArray[np.float64]
    scenario: Scenario
    success: bool
    message: str
    n_steps: int
    n_updates: int
    n_switches: int
    ts: float
    declared: tuple[Signal, ...]
    outputs: Mapping[str, npt.NDArray[np.float64]]

    if not TYPE_CHECKING:  # a type checker keeps refusing misspelt signals

        def __getattr__(self, name):
            # A declared output reads as an attribute too (res.e1_hat); only
            # called for names that are not fields.
            outputs = self.__dict__.get("outputs", {})
            if name in outputs:
                return outputs[name]
            declared = ", ".join(outputs) or "none"
            raise AttributeError(
                f"{type(self).__name__} has no signal {name!r} (this run's declared "
                f"outputs: {declared})"
            )

    def all_signals(self) -> tuple[Signal, ...]:
        """The plant's signals (:data:`SIGNALS`), then the run's declared
        outputs (:attr:`declared`)."""
        return SIGNALS + self.declared

    def series(self, name: str) -> npt.NDArray[np.float64]:
        """The values of the signal ``name``, of the plant's or declared."""
        if name in self.outputs:
            return self.outputs[name]
        return cast("npt.NDArray[np.float64]", getattr(self, name))

    @property
    def units(self) -> dict[str, str]:
        """Unit of each recorded signal, by name, the declared outputs' too
        (the commands' in this run's :attr:`command_unit`)."""
        return {
            s.name: self.command_unit if s.unit == _core.COMMAND_UNIT else s.unit
            for s in self.all_signals()
        }

    @property
    def kappa(self) -> npt.NDArray[np.float64]:
        """Total displacement kappa(z_i, t) = alpha + z theta, shape (n_t, N+1)."""
        return self.alpha + self.z[None, :] * self.theta[:, None]

    def metrics(self, **kwargs: Any) -> dict[str, Any]:
        """Table I metrics; see :func:`flexquant.metrics.table1_metrics`."""
        from .metrics import table1_metrics

        return table1_metrics(self, **kwargs)

    def to_pandas(self) -> pd.DataFrame:
        """The per-instant series (the scalar signals in the order of
        :data:`SIGNALS`, then the declared outputs) as a pandas DataFrame
        indexed by t (pandas imported lazily). It holds the time series
        only: the deflection profile ``alpha`` (t, z) and the node
        coordinates are in :meth:`to_xarray` and the .npz / .nc files."""
        import pandas as pd

        cols = {
            s.name: self.series(s.name)
            for s in self.all_signals()
            if s.shape == "scalar" and s.name != _TIME
        }
        return pd.DataFrame(cols, index=pd.Index(self.t, name=_TIME))

    def plot(self, ax: Any = None) -> ResultPlot:
        """The hub angle with theta_d, the tip, the torque, and the command
        with its quantized value; see :func:`flexquant.plotting.plot_result`.
        Returns a :class:`~flexquant.plotting.ResultPlot` (fig, axes, lines)."""
        from .plotting import plot_result

        return plot_result(self, ax=ax)

    def animate(self, path: str | os.PathLike[str], **options: Any) -> Path:
        """Writes an animation of the link to ``path`` (.gif with Pillow, .mp4
        when ffmpeg is installed: :data:`flexquant.io.ANIMATIONS`); see
        :func:`flexquant.animation.animate` for the options."""
        return ANIMATIONS.write(self, path, **options)

    def to_xarray(self) -> xarray.Dataset:
        """The result as an ``xarray.Dataset``: coordinates ``t`` [s] and
        ``z`` [m]; the time series on (t), the deflection profile ``alpha`` on
        (t, z) (absent when the run stored none), the declared outputs on (t),
        the energy works when recorded.
        Every variable has ``units`` and ``long_name`` attributes (from the
        core's signal table); the Dataset's attributes are
        :meth:`run_attrs`. Needs xarray (``pip install 'flexquant[xarray]'``)."""
        xr = optional("xarray", "to_xarray")
        data: dict[str, Any] = {}
        for s in self.all_signals():
            values = np.asarray(self.series(s.name))
            meta = {"units": s.unit, "long_name": s.doc}
            if s.name == _TIME:
                continue
            if s.shape == "scalar":
                data[s.name] = ((_TIME,), values, meta)
            elif s.shape == "profile":
                if values.size:
                    data[s.name] = ((_TIME, "z"), values, meta)
            elif values.size:  # energy works, recorded with energy_balance=True
                data[s.name] = ((_TIME,), values, meta)
        coords = {
            _TIME: (_TIME, np.asarray(self.t), {"units": "s", "long_name": "time"}),
            "z": ("z", np.asarray(self.z), {"units": "m", "long_name": "node coordinate"}),
        }
        ds: xarray.Dataset = xr.Dataset(data, coords=coords, attrs=self.run_attrs())
        return ds

    def run_attrs(self) -> dict[str, Any]:
        """What a file of the result says about the run: ``title`` (the
        scenario's name), ``source`` (flexquant's version), the counts
        ``n_steps``, ``n_updates``, ``n_switches``, ``ts``, ``success`` (0 or
        1: netCDF has no booleans), ``message``, and the scenario as TOML text
        under :data:`SCENARIO_KEY` (absent for one that cannot be written: a
        Python controller, nodal values given as functions).

        Returns
        -------
        dict
        """
        attrs: dict[str, Any] = {
            "title": self.scenario.name or "flexquant run",
            "source": f"flexquant {_core.__version__}",
            "n_steps": int(self.n_steps),
            "n_updates": int(self.n_updates),
            "n_switches": int(self.n_switches),
            "ts": float(self.ts),
            "success": int(bool(self.success)),
            "message": str(self.message),
        }
        try:
            attrs[SCENARIO_KEY] = self.scenario.to_toml()
        except InvalidParameterError:
            pass
        return attrs

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Writes the result in the format of the extension of ``path``
        (.npz, .nc, .csv, .parquet; :data:`flexquant.io.RESULTS`),
        atomically; returns the path."""
        return RESULTS.write(self, path)

    def _summary(self) -> list[tuple[str, str]]:
        sc = self.scenario
        t = self.t
        rows = [
            ("scenario", sc.name or "(unnamed)"),
            ("controller", type(sc.controller).__name__),
            ("status", "completed" if self.success else f"stopped: {self.message}"),
            ("recorded", f"{len(t)} instants, t = {t[0]:g} .. {t[-1]:g} s" if len(t) else "none"),
            ("grid", f"{len(self.z)} nodes ({sc.discretization}), {sc.scheme}, dt = {sc.dt:g} s"),
            ("steps", f"{self.n_steps} plant steps, {self.n_updates} control updates"),
            ("quantizer switches", str(self.n_switches)),
        ]
        if len(t):
            tip = self.tip
            rows.append(("final theta", f"{self.theta[-1]:.6g} rad (theta_d = {sc.theta_d:.6g})"))
            rows.append(("max |tip|", f"{np.nanmax(np.abs(tip)):.4g} m"))
        return rows

    def __repr__(self) -> str:
        sc = self.scenario
        t = self.t
        span = f"t = {t[0]:g}..{t[-1]:g} s, {len(t)} instants" if len(t) else "no instants"
        state = "" if self.success else ", stopped early"
        return (
            f"<SimResult {sc.name or 'unnamed'!s}: {type(sc.controller).__name__}, "
            f"{span}, {len(self.z)} nodes{state}>"
        )

    def _repr_html_(self) -> str:
        from .views import html_table

        return html_table(repr(self), self._summary())


def _signal_doc(s: Signal) -> str:
    shape = _SHAPE_TEXT[s.shape]
    text = textwrap.fill(
        f"{s.doc} [{s.unit}]", 79, initial_indent=" " * 8, subsequent_indent=" " * 8
    )
    return f"    {s.name} : numpy.ndarray, shape {shape}\n{text}"


_RESULT_DOC = """Recorded trajectory of one run.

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

    The attributes up to ``work_disturbance`` are the plant's recorded
    signals, from the core's table (also ``SimResult.signals``; their units
    are ``res.units``). The controller and the sensors declare their own
    when they are built (the proposed law's ``u_a``, ``e1_hat``, ``I_hat``,
    ``r_hat``, ``T_hat``; an expression or Python law's states by their
    names; the rig's sensors' ``theta_measured``, ``theta_dot_estimated``,
    ``tip_measured``): they are in ``outputs`` and read as attributes too
    (``res.e1_hat``).

    Attributes
    ----------
{signals}
    declared : tuple of Signal
        The outputs the run's controller and sensors declared.
    outputs : dict of str to numpy.ndarray, each shape (n_t,)
        Their values, by name.
    z : numpy.ndarray, shape (N+1,)
        Node coordinates [m].
    kappa : numpy.ndarray, shape (n_t, N+1)
        Total displacement alpha + z theta [m] (a property).
    scenario : Scenario
        The scenario that produced it.
    n_steps, n_updates : int
        Plant steps taken and control updates made.
    n_switches : int
        Number of control updates at which the quantizer's state (its output
        level) changed.
    ts : float
        Control period [s] (dt in the continuous-time loop).
    command_unit : str
        Unit of the commands u_d, v and their means: the drive's input,
        "N m" (the paper's chain) or "V" (a motor drive); signals listed in
        unit "command" above are in it.
    success, message : bool, str
        False and the reason for a run that stopped early (the ``partial`` of
        its exception).
    """

if TYPE_CHECKING:

    class SimResult(_SimResultMethods):
        """The fields of the class made below, as the type checker sees them:
        the signals of the core's table and z are arrays
        (``tests/simulate/test_signals.py`` holds this list to the table, so a
        misspelt signal is a type error; a declared output is read as
        ``res.outputs[name]``)."""

        t: npt.NDArray[np.float64]
        theta: npt.NDArray[np.float64]
        theta_dot: npt.NDArray[np.float64]
        tip: npt.NDArray[np.float64]
        energy: npt.NDArray[np.float64]
        tau: npt.NDArray[np.float64]
        u_d: npt.NDArray[np.float64]
        v: npt.NDArray[np.float64]
        theta_n: npt.NDArray[np.float64]
        u_d_mean: npt.NDArray[np.float64]
        v_mean: npt.NDArray[np.float64]
        tau_mean: npt.NDArray[np.float64]
        alpha: npt.NDArray[np.float64]
        work_tau: npt.NDArray[np.float64]
        work_damping: npt.NDArray[np.float64]
        work_disturbance: npt.NDArray[np.float64]
        z: npt.NDArray[np.float64]
        declared: tuple[Signal, ...]
        outputs: Mapping[str, npt.NDArray[np.float64]]
        n_steps: int
        n_updates: int
        n_switches: int
        ts: float
        command_unit: str
        scenario: Scenario
        success: bool
        message: str

        def __init__(self, **fields: Any) -> None: ...

else:
    SimResult = dataclasses.make_dataclass(
        "SimResult",
        [(s.name, np.ndarray) for s in SIGNALS]
        + [
            ("z", np.ndarray),
            ("declared", tuple),
            ("outputs", dict),
            ("n_steps", int),
            ("n_updates", int),
            ("n_switches", int),
            ("ts", float),
            ("command_unit", str),
            ("scenario", Scenario),
            ("success", bool, dataclasses.field(default=True)),
            ("message", str, dataclasses.field(default="completed")),
        ],
        bases=(_SimResultMethods,),
        namespace={
            "__module__": __name__,
            "__doc__": _RESULT_DOC.format(
                signals="\n".join(_signal_doc(s) for s in SIGNALS),
            ),
        },
        frozen=True,
        eq=False,
        repr=False,
    )


def simulate(scenario: Scenario | None = None, /, **changes: Any) -> SimResult:
    """Runs one scenario in the Rust core and returns its :class:`SimResult`.

    ``simulate()`` runs the default :class:`Scenario` (the paper's plant,
    initial shape and disturbance, no control); keyword arguments change its
    fields, e.g. ``simulate(controller=PIDController(), theta_d=0.26)`` or
    ``simulate(paper_scenario, t_end=2.0)``.

    The run releases the GIL and stops with ``KeyboardInterrupt`` on Ctrl-C.

    Parameters
    ----------
    scenario : Scenario, optional
        What to run (positional only); the default :class:`Scenario` when omitted.
    **changes
        Fields of the scenario to change first, as :meth:`Scenario.replace`
        takes them.

    Returns
    -------
    SimResult

    Raises
    ------
    InvalidParameterError
        A bad parameter (also a ``ValueError``), naming it.
    DivergedError
        The run diverged; the exception states the time and holds the record
        until then in ``partial``.

    Examples
    --------
    >>> import flexquant as fq
    >>> res = fq.simulate(fq.scenarios.paper("pid"), t_end=0.5)
    >>> res.alpha.shape == (len(res.t), res.scenario.n_nodes + 1)
    True
    >>> round(float(res.tip[0]), 4)  # alpha(L, 0) = 0.5 L^2
    0.0878
    """
    sc = scenario if scenario is not None else Scenario()
    if not isinstance(sc, Scenario):
        raise TypeError(f"scenario must be a flexquant.Scenario, got {type(sc).__name__}")
    if changes:
        sc = sc.replace(**changes)
    cfg = sc.to_core()
    ctl = sc.controller
    try:
        if isinstance(ctl, PythonController):
            out = _core.simulate(cfg, *core_law(ctl))
        else:
            out = _core.simulate(cfg)
    except BaseException as exc:
        # A run that stopped early hands back what it recorded as `exc.partial`.
        partial = getattr(exc, "partial", None)
        if isinstance(partial, dict):
            # An attribute the core's exceptions carry, not declared on them.
            exc.partial = _result(partial, sc, success=False, message=str(exc))  # type: ignore[attr-defined]
        raise
    return _result(out, sc)


def core_law(
    ctl: PythonController,
) -> tuple[
    Callable[[tuple[Any, ...], tuple[float, ...]], float],
    Callable[[tuple[Any, ...], tuple[float, ...]], Sequence[float]] | None,
    list[tuple[str, float]],
    bool,
]:
    """A Python law as the core runs it, before a run: its command and
    rates called with the measurement's values in the core's order and the
    states as a tuple, its states (name, initial value) and whether it
    reads the profile. Calls the law's ``reset()`` here, not from the core,
    so that an exception it raises reaches the caller unchanged (the core's
    controller reset has no error to return)."""
    if ctl.reset is not None:
        ctl.reset()
    law, make = ctl.law, Measurement._make
    states, profile = ctl.initial_states(), ctl.profile
    if ctl.rates is None:

        def command(values: tuple[Any, ...], x: tuple[float, ...]) -> float:
            return float(law(make(values)))

        return command, None, states, profile
    rate_law = ctl.rates

    def stateful(values: tuple[Any, ...], x: tuple[float, ...]) -> float:
        return float(law(make(values), x))

    def rates(values: tuple[Any, ...], x: tuple[float, ...]) -> Sequence[float]:
        return [float(r) for r in rate_law(make(values), x)]

    return stateful, rates, states, profile


def _result(
    out: dict[str, Any], sc: Scenario, success: bool = True, message: str = "completed"
) -> SimResult:
    z = grid(sc.n_nodes, sc.plant.L)
    arrays = {s.name: out[s.name] for s in SIGNALS}
    declared = tuple(Signal(o["name"], o["unit"], o["doc"]) for o, _ in out["outputs"])
    return SimResult(
        **arrays,
        z=z,
        declared=declared,
        outputs={o["name"]: v for o, v in out["outputs"]},
        n_steps=out["n_steps"],
        n_updates=out["n_updates"],
        n_switches=out["n_switches"],
        ts=out["ts"],
        command_unit=out["command_unit"],
        scenario=sc,
        success=success,
        message=message,
    )


def _per_node(discretization: str) -> int:
    if discretization not in DISCRETIZATIONS:
        raise invalid(
            "discretization", repr(discretization), f"must be one of {', '.join(DISCRETIZATIONS)}"
        )
    return 2 if discretization == "hermite" else 1


def natural_frequencies(
    plant: PlantParams | None = None,
    n_nodes: int = DEFAULT_N_NODES,
    count: int = 5,
    clamped_hub: bool = False,
    discretization: str = DEFAULT_DISCRETIZATION,
) -> npt.NDArray[np.float64]:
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
    N^4): about 1e-5 at 1000 finite-difference intervals, 1e-4 at 2000.

    Parameters
    ----------
    plant : PlantParams, optional
        The link and hub; the default :class:`PlantParams` when omitted.
    n_nodes : int, optional
        Grid intervals N.
    count : int, optional
        How many frequencies, at most the grid's unknowns.
    clamped_hub : bool, optional
        Hold theta = 0 instead of a free hub.
    discretization : {"hermite", "finite_difference"}, optional
        The grid's kind.

    Returns
    -------
    numpy.ndarray
        ``count`` angular frequencies [rad/s], ascending.

    Examples
    --------
    >>> import flexquant as fq
    >>> fq.natural_frequencies(fq.PlantParams.paper(), count=3).round(1)
    array([ 32. , 158.6, 440.9])
    """
    plant = plant if plant is not None else PlantParams()
    per = _per_node(discretization)
    n = check_int("n_nodes", n_nodes, _core.MIN_NODES, _core.MAX_NODES)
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
    below it.

    Parameters
    ----------
    plant : PlantParams, optional
        The link and hub; the default :class:`PlantParams` when omitted.
    n_nodes : int, optional
        Grid intervals N.
    discretization : {"hermite", "finite_difference"}, optional
        The grid's kind.

    Returns
    -------
    float
        The step limit [s].
    """
    plant = plant if plant is not None else PlantParams()
    _per_node(discretization)
    n = check_int("n_nodes", n_nodes, _core.MIN_NODES, _core.MAX_NODES)
    return _core.explicit_dt_max(plant.to_dict(), n, discretization)
