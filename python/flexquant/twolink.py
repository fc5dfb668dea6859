"""Two flexible links in series (beyond the paper: its future work).

A planar arm in the horizontal plane: joint 1 on a fixed base turns link 1,
the elbow (joint 2's motor) rides on link 1's tip and turns link 2, which
carries the payload. Each :class:`Joint` is a link with its own initial
state, load, controller and actuator chain, built from the single link's
components; :class:`TwoLinkScenario` is the arm. The model and its
derivation are the docs' two-link page; the core is ``fm_core::twolink``.

Example::

    import flexquant as fq
    arm = fq.scenarios.two_link("pid")
    res = arm.simulate(t_end=1.0)
    res.theta_2[-1], res.tip_1.max()
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple, cast

import numpy as np
import numpy.typing as npt

from . import _core
from .config import (
    SCHEMA_VERSION,
    Controller,
    DeadZone,
    Disturbance,
    Drive,
    InitialCondition,
    PlantParams,
    PythonController,
    Quantizer,
    Saturation,
    Sensors,
    add_commented,
    check_int,
    field_docs,
    grid,
    on_grid,
    versioned,
)
from .errors import invalid
from .linear import LTI
from .schema import (
    CATALOG,
    CORE,
    MIGRATIONS,
    Component,
    choices,
    components_of,
    from_dict,
    set_path,
)
from .simulate import core_law

if TYPE_CHECKING:
    import pandas as pd


class Joint(Component, slot="joint", kind=""):
    """One joint of the arm with the link it turns."""

    field_slots: ClassVar[dict[str, str]] = {"link": "plant"}

    link: PlantParams = CORE
    initial: InitialCondition = CORE
    disturbance: Disturbance = CORE
    controller: Controller = CORE
    command_gain: float = CORE
    chain: tuple[str, ...] = CORE
    saturation: Saturation | None = CORE
    quantizer: Quantizer | None = CORE
    dead_zone: DeadZone | None = CORE
    drive: Drive = CORE
    theta_d: float = CORE
    sensors: Sensors | None = CORE

    def validate(self) -> Joint:
        """Checks every field, the components inside included, against its
        allowed values in the core (a nodal field given as a function on the
        arm's default grid); returns self."""
        z = grid(CATALOG[("twolink", "")]["default"]["n_nodes"], self.link.L)
        _core.check({"joint": self.to_dict(on_grid(z, "joint"))}, True)
        return self


class ArmController(Component, slot="arm_controller"):
    """Base of the laws across both joints, at a :class:`TwoLinkScenario`'s
    ``arm_controller`` (the joints' own controllers then none). They read
    both joints' signals named by :data:`flexquant.MEASURED` with the
    joint's suffix (``theta_1``, ``tip_dot_2``, ``tau_last_1``; the list is
    :data:`ARM_READS`), through each joint's sensors where it has them."""


class ArmFeedback(ArmController, kind="feedback"):
    """A static feedback across both joints (an LQR for the pair; see
    :meth:`TwoLinkScenario.lti`). ``gain`` has two rows (joint 1, joint 2)
    of one value per input; each joint's angle is read as its error."""

    inputs: tuple[str, ...] = CORE
    gain: tuple[tuple[float, ...], ...] = CORE


class ArmLinear(ArmController, kind="linear"):
    """A linear state-space law across both joints, u = C x + D y,
    x' = A x + B y, on the arm's signals ``inputs`` (:data:`ARM_READS` and
    ``theta_d_1``, ``theta_d_2``): a controller designed on
    :meth:`TwoLinkScenario.lti` (an observer-based one, say) runs as
    designed. ``c`` and ``d`` have two rows (joint 1, joint 2); the state
    steps exactly under zero-order hold over each control period (or is the
    law's own step with ``period``, which must be the arm's ``ts``) and is
    recorded as ``x_1``, ``x_2``, ..."""

    inputs: tuple[str, ...] = CORE
    a: tuple[tuple[float, ...], ...] = CORE
    b: tuple[tuple[float, ...], ...] = CORE
    c: tuple[tuple[float, ...], ...] = CORE
    d: tuple[tuple[float, ...], ...] = CORE
    x0: tuple[float, ...] = CORE
    period: float | None = CORE


class ArmExpression(ArmController, kind="expression"):
    """A law across both joints written as expressions, compiled and run in
    the core as an :class:`~flexquant.ExpressionController` is.

    ``command_1`` and ``command_2`` are the joints' commands, over both
    joints' signals (:data:`ARM_READS`), ``t``, ``theta_d_1``,
    ``theta_d_2`` and the law's ``params``, ``defs`` and ``states`` (shared
    by both commands, each recorded under its name)::

        ArmExpression(
            command_1="-kp*e_1 - kd*theta_dot_1 - kc*tip_2",
            command_2="-kp*e_2 - kd*theta_dot_2 - ki*z",
            params={"kp": 0.3, "kd": 0.28, "kc": 0.5, "ki": 0.1},
            defs={"e_1": "theta_1 - theta_d_1", "e_2": "theta_2 - theta_d_2"},
            states={"z": ("e_2", 0.0)},
        )
    """

    command_1: str = CORE
    command_2: str = CORE
    params: Mapping[str, float] = CORE
    defs: Mapping[str, str] = CORE
    states: Mapping[str, Any] = CORE

    def __post_init__(self) -> None:
        super().__post_init__()
        self.validate()  # compiles the law: a bad expression is refused here


def _arm_controller_of_a_single_kind(d: Mapping[str, Any]) -> Mapping[str, Any]:
    """An arm_controller table of the layout before the slot had kinds: a
    feedback."""
    return d if "kind" in d else {"kind": ArmFeedback.kind, **d}


MIGRATIONS["arm_controller"] = _arm_controller_of_a_single_kind

#: The signals a law across both joints reads (besides ``t`` and
#: ``theta_d_1``, ``theta_d_2``): each joint's measured signals with its
#: suffix, from the core.
ARM_READS: tuple[str, ...] = choices("arm_controller", "feedback", "inputs")


class TwoLinkScenario(Component, slot="twolink", kind=""):
    """The two-link arm: its joints, the elbow and payload, the grid, the
    step, the control period and the horizon. Run it with :meth:`simulate`."""

    field_slots: ClassVar[dict[str, str]] = {"joints": "joint"}

    joints: tuple[Joint, Joint] = CORE
    arm_controller: ArmController | None = CORE
    elbow_mass: float = CORE
    elbow_inertia: float = CORE
    payload_mass: float = CORE
    payload_inertia: float = CORE
    n_nodes: int = CORE
    modes: int | None = CORE
    dt: float = CORE
    ts: float = CORE
    t_end: float = CORE
    stride: int = CORE
    store_profile: bool = CORE
    max_output_bytes: int = CORE
    name: str = CORE

    def _normalise(self, ranges: bool = False) -> None:
        joints: Any = self.joints
        if isinstance(joints, list):
            joints = tuple(joints)
        if not (isinstance(joints, tuple) and all(isinstance(j, Joint | Mapping) for j in joints)):
            raise invalid("joints", repr(joints)[:60], "must be two Joint objects or their tables")
        joints = components_of("joint", joints, "joints")
        if len(joints) != 2:
            count = f"{len(joints)} joints"
            raise invalid("joints", count, "must list exactly two joints, from the base out")
        object.__setattr__(self, "joints", joints)
        law: Any = self.arm_controller  # a table is read as its component
        if isinstance(law, Mapping):
            object.__setattr__(self, "arm_controller", from_dict("arm_controller", law))
        super()._normalise(ranges)

    @classmethod
    def _path(cls, name: str) -> str:
        return name

    def to_core(self) -> dict[str, Any]:
        """The dict the core runs: :meth:`to_dict` with each joint's nodal
        fields given as functions of z (or constants) evaluated on its
        link's grid (a Python law at a joint as ``none``: :meth:`simulate`
        hands it to the core)."""
        # The joints are written below, each on its own grid.
        out = self.to_dict(lambda path, f: None)
        joints = []
        for i, j in enumerate(self.joints, start=1):
            z = grid(self.n_nodes, j.link.L)
            joints.append(j.to_dict(on_grid(z, f"joints.{i}")))
        out["joints"] = joints
        return out

    def to_toml(self) -> str:
        """The arm as the text of a TOML file: ``schema_version`` first, each
        setting after a comment with its meaning and unit (the core's field
        docs), each joint a ``[[joints]]`` table. A Python law cannot be
        written (an expression law can)."""
        import tomlkit

        d = self.to_dict()
        doc = tomlkit.document()
        doc.add(tomlkit.comment("flexquant two-link arm. Units are SI (m, s, rad, N, kg)."))
        doc.add(
            tomlkit.comment(
                "Load with flexquant.TwoLinkScenario.load(path); run it with "
                "`flexquant two-link --scenario PATH` or name it in a sweep file."
            )
        )
        docs = field_docs(self.slot, "")
        docs["schema_version"] = "Layout of this file (flexquant.config.SCHEMA_VERSION)."
        top = {"schema_version": SCHEMA_VERSION, **{k: v for k, v in d.items() if k != "joints"}}
        add_commented(doc, top, docs, False)
        if "arm_controller" in d:
            doc.add("arm_controller", _commented_table(d["arm_controller"], "arm_controller"))
        joints = tomlkit.aot()
        for j in d["joints"]:
            joints.append(_commented_table(j, "joint"))
        doc.add("joints", joints)
        return tomlkit.dumps(doc)

    def save(self, path: str | Path) -> None:
        """Writes the arm to a TOML file (:meth:`to_toml`), atomically: a
        reader of ``path`` sees the previous file or the new one, never a
        part."""
        from .files import atomic_write

        text = self.to_toml()
        with atomic_write(path) as fh:
            fh.write(text.encode("utf-8"))

    @classmethod
    def load(cls, path: str | Path) -> TwoLinkScenario:
        """Reads an arm from a TOML file (the layout of :meth:`to_toml`). A
        file that is not UTF-8 TOML or is empty raises
        :class:`~flexquant.errors.ConfigFileError`."""
        from .files import read_toml

        return cls.from_dict(versioned(read_toml(path, "scenario")))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TwoLinkScenario:
        """Inverse of :meth:`to_dict`; unknown fields and kinds raise."""
        return cast(TwoLinkScenario, from_dict("twolink", d))

    def set(self, path: str, value: Any) -> TwoLinkScenario:
        """A copy with the field at a dotted path changed:
        ``arm.set("joints.2.controller.kp", 3.0)`` (joints are 1-based)."""
        return set_path(self, path, value)

    def validate(self) -> TwoLinkScenario:
        """Checks the whole arm as a run would before it starts; returns self."""
        _core.validate_two_link(self.to_core())
        return self

    def frequencies(self, theta_2: float = 0.0, locked: bool = True) -> npt.NDArray[np.float64]:
        """Natural frequencies [rad/s] of the straight arm at rest with the
        elbow at ``theta_2`` [rad], ascending: joints held (``locked``) or free
        (then the first two are the rigid motions, 0)."""
        return _core.two_link_frequencies(self.to_core(), float(theta_2), bool(locked))

    def lti(self, theta_2: float, modes: int | None = None) -> LTI:
        """The arm linearised about the straight arm at rest with the elbow
        at ``theta_2`` [rad], as an :class:`~flexquant.LTI`: inputs
        ``u_1``, ``u_2`` (the joints' law outputs, through each joint's
        command_gain and drive; the quantizers and dead zones are the
        nonlinearity left out), outputs ``theta_1``, ``theta_dot_1``,
        ``tip_1``, ``tip_dot_1``, ``tip_slope_1`` and the same of joint 2
        (signals an :class:`ArmFeedback` reads). ``modes`` keeps the two
        rigid motions and the first ``modes`` flexible modes (the joints
        free); None: the full model."""
        from scipy import linalg

        lin = _core.two_link_linear(self.to_core(), float(theta_2))
        m, c, k, f = lin["mass"], lin["damping"], lin["stiffness"], lin["forces"]
        rows = dict(lin["positions"])
        n = m.shape[0]
        names = list(lin["coordinates"])
        freqs = None
        if modes is not None:
            count = check_int("modes", modes, 1, n - 2)
            w2, phi = linalg.eigh(k, m)
            keep = phi[:, : count + 2]
            w2 = np.maximum(w2[: count + 2], 0.0)
            w2[:2] = 0.0  # the joints' rigid motions
            m, c, k, f = np.eye(count + 2), keep.T @ c @ keep, np.diag(w2), keep.T @ f
            rows = {name: row @ keep for name, row in rows.items()}
            names = [f"eta_{i}" for i in range(count + 2)]
            freqs = np.sqrt(w2)
            n = count + 2
        minv = np.linalg.inv(m)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ c]])
        b = np.vstack([np.zeros((n, 2)), minv @ f])
        outputs, out_rows = [], []
        for j in (1, 2):
            for name, rate in (("theta", "theta_dot"), ("tip", "tip_dot"), ("tip_slope", None)):
                row = rows[f"{name}_{j}"]
                outputs.append(f"{name}_{j}")
                out_rows.append(np.concatenate([row, np.zeros(n)]))
                if rate is not None:
                    outputs.append(f"{rate}_{j}")
                    out_rows.append(np.concatenate([np.zeros(n), row]))
        cm = np.array(out_rows)
        return LTI(
            a=a,
            b=b,
            c=cm,
            d=np.zeros((len(outputs), 2)),
            states=(*names, *(f"{x}_dot" for x in names)),
            inputs=("u_1", "u_2"),
            outputs=tuple(outputs),
            mass=m,
            damping=c,
            stiffness=k,
            forces=f,
            static_residual=np.zeros((len(outputs), 2)),
            frequencies=freqs,
        )

    def simulate(self, **changes: Any) -> TwoLinkResult:
        """Runs the arm in the core (changing fields first, as
        :meth:`replace` takes them) and returns its :class:`TwoLinkResult`.
        A run that stops early raises with its record in ``partial``. A
        :class:`~flexquant.PythonController` at a joint reads that joint's
        :class:`~flexquant.Measurement` (its ``alpha``, with
        ``profile=True``, its link's deflection profile)."""
        sc = self.replace(**changes) if changes else self
        cfg = sc.to_core()
        try:
            laws = [core_law(j.controller) if isinstance(j.controller, PythonController) else None
                    for j in sc.joints]  # fmt: skip
            out = _core.simulate_two_link(cfg, laws if any(laws) else None)
        except BaseException as exc:
            partial = getattr(exc, "partial", None)
            if isinstance(partial, dict):
                exc.partial = TwoLinkResult._of(partial, sc, str(exc))  # type: ignore[attr-defined]
            raise
        return TwoLinkResult._of(out, sc, "")


def _commented_table(d: Mapping[str, Any], slot: str) -> Any:
    """The table of the component ``d`` at ``slot``, each value after its
    field's doc, its components as tables of theirs."""
    import tomlkit

    table = tomlkit.table()
    cls = Component.registry.get(slot, {}).get(str(d.get("kind", "")))
    add_commented(table, d, field_docs(slot, str(d.get("kind", ""))), False)
    for key, value in d.items():
        if isinstance(value, Mapping):
            inner = cls.slot_of(key) if cls is not None else None
            table.add(key, _commented_table(value, inner) if inner else value)
    return table


class ArmSignal(NamedTuple):
    """One recorded signal of the arm.

    Parameters
    ----------
    name : str
        Its name in the result (``theta_1``, ``e1_hat_2``, ...).
    unit : str
        Its unit.
    doc : str
        One line: what it is.
    """

    name: str
    unit: str
    doc: str


#: The arm's recorded signals, joints expanded (``theta_1``, ``theta_2``, ...),
#: in the core's order; a run adds its controllers' outputs (``{name}_{joint}``).
SIGNALS: tuple[ArmSignal, ...] = tuple(
    ArmSignal(d["name"], d["unit"], d["doc"]) for d in _core.two_link_signals()
)


@dataclasses.dataclass(frozen=True, repr=False)
class TwoLinkResult:
    """A two-link run's record: every signal by name (``res.theta_1``,
    ``res.series("tip_2")``) and both links' profiles. Made by
    :meth:`TwoLinkScenario.simulate`.

    Parameters
    ----------
    scenario : TwoLinkScenario
        What was run.
    t : numpy.ndarray
        The recorded instants [s].
    signals : tuple of ArmSignal
        The arm's signals (:data:`SIGNALS`), then its controllers' outputs.
    values : mapping of str to numpy.ndarray
        Each signal's values at ``t``.
    alpha_1, alpha_2 : numpy.ndarray
        Each link's nodal deflections (n_t, N+1), in its own frame; (n_t, 0)
        without ``store_profile``.
    z_1, z_2 : numpy.ndarray
        Each link's nodes [m].
    n_steps : int
        Plant steps taken.
    success : bool
        Whether the run reached its horizon.
    message : str
        Why it stopped early; empty on success.
    """

    scenario: TwoLinkScenario
    t: npt.NDArray[np.float64]
    signals: tuple[ArmSignal, ...]
    values: Mapping[str, npt.NDArray[np.float64]]
    alpha_1: npt.NDArray[np.float64]
    alpha_2: npt.NDArray[np.float64]
    z_1: npt.NDArray[np.float64]
    z_2: npt.NDArray[np.float64]
    n_steps: int
    success: bool
    message: str

    @classmethod
    def _of(cls, out: Mapping[str, Any], sc: TwoLinkScenario, message: str) -> TwoLinkResult:
        signals = tuple(ArmSignal(s["name"], s["unit"], s["doc"]) for s, _ in out["signals"])
        values = {s["name"]: v for s, v in out["signals"]}
        return cls(
            scenario=sc,
            t=out["t"],
            signals=signals,
            values=values,
            alpha_1=out["profiles"][0],
            alpha_2=out["profiles"][1],
            z_1=out["nodes"][0],
            z_2=out["nodes"][1],
            n_steps=out["n_steps"],
            success=not message,
            message=message,
        )

    if not TYPE_CHECKING:

        def __getattr__(self, name):
            values = self.__dict__.get("values", {})
            if name in values:
                return values[name]
            raise AttributeError(
                f"TwoLinkResult has no signal {name!r} (its signals: {', '.join(values)})"
            )

    def series(self, name: str) -> npt.NDArray[np.float64]:
        """The values of the signal ``name``."""
        if name not in self.values:
            raise invalid("name", repr(name), f"must be one of {', '.join(self.values)}")
        return self.values[name]

    def units(self) -> dict[str, str]:
        """Each signal's unit."""
        return {s.name: s.unit for s in self.signals}

    def to_pandas(self) -> pd.DataFrame:
        """Every signal as a column, indexed by ``t``."""
        import pandas as pd

        return pd.DataFrame(dict(self.values), index=pd.Index(self.t, name="t"))

    def __repr__(self) -> str:
        status = "ok" if self.success else f"stopped: {self.message}"
        return (
            f"TwoLinkResult({len(self.t)} instants to t = {self.t[-1] if len(self.t) else 0:g} s, "
            f"{len(self.signals)} signals, {status})"
        )


__all__ = [
    "ARM_READS",
    "ArmController",
    "ArmExpression",
    "ArmFeedback",
    "ArmLinear",
    "ArmSignal",
    "Joint",
    "SIGNALS",
    "TwoLinkResult",
    "TwoLinkScenario",
]
