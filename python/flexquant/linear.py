"""The semi-discrete plant as a linear time-invariant system, for designs on
a linear model (python-control, SciPy) and for checking them on the PDE.

:func:`lti` exports the plant of a run (the same discretisation and grid,
built by the core, ``fm_core::lti``) in first-order form::

    x' = A x + B u,   y = C x + D u,   x = (q, theta, q', theta'),

with the inputs u = (``tau``, ``disturbance``): the hub torque and a
disturbance F(z, t) = d(t) f(z) of a given spatial profile f; a scenario
whose drive stage is not the direct one (a gain, the rig's motor) adds
``command``, the drive's input (volts on the rig), with the drive's torque
linearised at rest (the motor's back-EMF is then in the damping, and
``tau`` a torque at the hub besides the drive's). Outputs are
named: every signal a controller measures (:data:`MEASURED`, read from the
core's table, so a signal added there is an output here), every state,
``root_curvature`` (alpha_zz(0, t)), and ``NAME_dot`` for any output of
positions (``tip_dot``). ``modes=n`` truncates to the rigid mode and the
first n flexible modes; the static gain of the dropped modes is then added
as a feedthrough (``static_correction=True``, the default) or only reported
(:attr:`LTI.static_residual`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from . import _core
from .config import PlantParams, Scenario, check_int
from .errors import invalid
from .schema import short

if TYPE_CHECKING:
    from .twolink import TwoLinkScenario

Array = npt.NDArray[np.float64]


@dataclasses.dataclass(frozen=True, eq=False)
class LTI:
    """A linear model of the link: x' = a x + b u, y = c x + d u, with named
    inputs, outputs and states (see the module docs). ``mass``, ``damping``,
    ``stiffness`` and ``forces`` are the second-order form
    M x'' + C x' + K x = F u on (q, theta) (for a modal model: on the modal
    coordinates, M = I). Made by :func:`~flexquant.lti`.

    Attributes
    ----------
    a, b, c, d : numpy.ndarray
        The state-space matrices.
    states, inputs, outputs : tuple of str
        The names of x, u and y, in order.
    mass, damping, stiffness, forces : numpy.ndarray
        M, C, K and F of the second-order form.
    static_residual : numpy.ndarray
        The static gain of the dropped modes, outputs x inputs (zeros for the
        full model): ``d`` holds it with ``static_correction``.
    frequencies : numpy.ndarray or None
        The kept modes' omega [rad/s] (rigid mode first) of a modal model,
        else None.
    """

    a: Array
    b: Array
    c: Array
    d: Array
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    mass: Array
    damping: Array
    stiffness: Array
    forces: Array
    #: The static gain of the dropped modes, outputs x inputs (zeros for
    #: the full model): D holds it with ``static_correction``.
    static_residual: Array
    frequencies: Array | None = None

    @property
    def n_states(self) -> int:
        return int(self.a.shape[0])

    def poles(self) -> npt.NDArray[np.complex128]:
        """The eigenvalues of a, sorted by imaginary part, then real part."""
        ev = np.linalg.eigvals(self.a).astype(complex)
        return ev[np.lexsort((ev.real, ev.imag))]

    def frequency_response(
        self, omega: npt.ArrayLike, input: str = "tau", output: str = "tip"
    ) -> npt.NDArray[np.complex128]:
        """G(j omega) = c (j omega I - a)^-1 b + d of one channel, for each
        angular frequency in ``omega`` [rad/s]."""
        i = _index(self.inputs, input, "input")
        o = _index(self.outputs, output, "output")
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        eye = np.eye(self.n_states)
        out = np.empty(w.shape, dtype=complex)
        for k, wk in enumerate(w):
            x = np.linalg.solve(1j * wk * eye - self.a, self.b[:, i])
            out[k] = self.c[o] @ x + self.d[o, i]
        return out

    def select(
        self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None
    ) -> LTI:
        """The model restricted to some inputs and outputs, by name."""
        ii = [_index(self.inputs, n, "input") for n in (inputs or self.inputs)]
        oo = [_index(self.outputs, n, "output") for n in (outputs or self.outputs)]
        return dataclasses.replace(
            self,
            b=self.b[:, ii],
            c=self.c[oo],
            d=self.d[np.ix_(oo, ii)],
            inputs=tuple(self.inputs[i] for i in ii),
            outputs=tuple(self.outputs[o] for o in oo),
            forces=self.forces[:, ii],
            static_residual=self.static_residual[np.ix_(oo, ii)],
        )

    def to_control(self) -> Any:
        """A ``control.StateSpace`` with the names of inputs, outputs and
        states (python-control, an optional dependency:
        ``pip install "flexquant[control]"``)."""
        try:
            import control
        except ImportError as e:
            raise ImportError(
                "LTI.to_control() needs python-control: pip install control "
                '(or pip install "flexquant[control]"); LTI.to_scipy() and the raw '
                "matrices a, b, c, d need nothing more"
            ) from e
        return control.ss(
            self.a,
            self.b,
            self.c,
            self.d,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            states=list(self.states),
            name="flexquant_plant",
        )

    def to_scipy(self) -> Any:
        """A ``scipy.signal.StateSpace`` (SciPy keeps no names: they are
        :attr:`inputs`, :attr:`outputs`, :attr:`states` in order)."""
        from scipy import signal

        return signal.StateSpace(self.a, self.b, self.c, self.d)


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    if name not in names:
        raise invalid(what, repr(name), f"must be one of {', '.join(names)}")
    return names.index(name)


def lti(
    system: Scenario | PlantParams | TwoLinkScenario | None = None,
    *,
    n_nodes: int | None = None,
    discretization: str | None = None,
    outputs: Sequence[str] | None = None,
    disturbance_profile: float | npt.ArrayLike | Callable[[Array], Any] | None = None,
    modes: int | None = None,
    static_correction: bool = True,
    theta_2: float | None = None,
) -> LTI:
    """The plant of a scenario (its plant, grid and discretisation) or of a
    :class:`PlantParams` (on the default grid) as an :class:`LTI`; of a
    :class:`TwoLinkScenario`, the arm linearised about the elbow angle
    ``theta_2`` (:meth:`TwoLinkScenario.lti`).

    Parameters
    ----------
    system
        A :class:`Scenario`, a :class:`PlantParams` or a
        :class:`TwoLinkScenario`; None: the paper's plant.
    n_nodes, discretization
        Override the scenario's grid (as :class:`Scenario` takes them).
    outputs
        Output names; None: every measured signal (:data:`MEASURED`), then
        ``tip_dot`` and ``root_curvature``. Also any state name
        (``alpha_5``, ``theta``, ``alpha_dot_5``, ...) and ``NAME_dot`` for an
        output of positions. An unknown name raises
        :class:`~flexquant.errors.InvalidParameterError` naming ``outputs``
        and listing the allowed ones.
    disturbance_profile
        f(z) of the ``disturbance`` input, F(z, t) = d(t) f(z) [N/m per
        unit]: a constant, the N + 1 nodal values, or a function of z;
        None: 1 (uniform).
    modes
        Keep the rigid mode and the first ``modes`` flexible modes (1 to the
        number of beam unknowns of the grid); None: the full model.
    static_correction
        With ``modes``: add the static gain of the dropped modes as a
        feedthrough D (residual flexibility), so that the truncated model's
        low-frequency response equals the full one's; its value is
        :attr:`LTI.static_residual` either way.
    theta_2
        Of a two-link arm only: the elbow angle [rad] of the straight arm at
        rest it is linearised about (required there); ``modes`` then keeps
        the rigid motions and the first ``modes`` flexible modes.

    Returns
    -------
    LTI

    Examples
    --------
    The rigid mode and two flexible modes of the paper's plant, from the hub
    torque and a uniform load to the hub angle and the tip:

    >>> import flexquant as fq
    >>> model = fq.lti(fq.scenarios.paper("pid"), outputs=["theta", "tip"], modes=2)
    >>> model.a.shape, model.inputs, model.outputs
    ((6, 6), ('tau', 'disturbance'), ('theta', 'tip'))
    """
    from .twolink import TwoLinkScenario  # here: twolink builds on this module

    if isinstance(system, TwoLinkScenario):
        given = {
            "n_nodes": n_nodes,
            "discretization": discretization,
            "outputs": outputs,
            "disturbance_profile": disturbance_profile,
        }
        for name, value in given.items():
            if value is not None:
                raise invalid(name, short(value), "applies to a single link, not the two-link arm")
        if not static_correction:
            raise invalid("static_correction", "False", "applies to a single link")
        if theta_2 is None:
            raise invalid("theta_2", None, "the two-link arm is linearised about an elbow angle")
        return system.lti(theta_2, modes)
    if theta_2 is not None:
        raise invalid("theta_2", short(theta_2), "applies to the two-link arm")
    if system is None:
        sc = Scenario()
    elif isinstance(system, Scenario):
        sc = system
    elif isinstance(system, PlantParams):
        sc = Scenario(plant=system)
    else:
        raise invalid(
            "system",
            type(system).__name__,
            "must be a Scenario, a PlantParams or a TwoLinkScenario",
        )
    if n_nodes is not None:
        sc = sc.replace(n_nodes=n_nodes)
    if discretization is not None:
        sc = sc.replace(discretization=discretization)
    config = sc.to_core()
    z = _core.grid(sc.n_nodes, sc.plant.L)
    profile = None
    if disturbance_profile is not None:
        f = disturbance_profile
        arr = np.asarray(f(z) if callable(f) else f)
        if arr.dtype.kind not in "iuf":
            raise invalid("disturbance_profile", f"(values of type {arr.dtype})", "must be real")
        profile = np.broadcast_to(arr.astype(float), z.shape).copy() if arr.ndim == 0 else arr
        if profile.shape != z.shape:
            raise invalid(
                "disturbance_profile", f"(shape {arr.shape})", f"needs {z.size} nodal values"
            )
        profile = np.ascontiguousarray(profile, dtype=float)
    raw = _core.lti(config, None if outputs is None else [str(o) for o in outputs], profile)
    ny, nu = raw["d"].shape
    full = LTI(
        a=raw["a"],
        b=raw["b"],
        c=raw["c"],
        d=raw["d"],
        states=tuple(raw["states"]),
        inputs=tuple(raw["inputs"]),
        outputs=tuple(raw["outputs"]),
        mass=raw["mass"],
        damping=raw["damping"],
        stiffness=raw["stiffness"],
        forces=raw["forces"],
        static_residual=np.zeros((ny, nu)),
    )
    if modes is None:
        return full
    n_flex = full.mass.shape[0] - 1
    n = check_int("modes", modes, 1, n_flex)
    return _truncate(full, n, bool(static_correction))


def modal_basis(sys: LTI) -> tuple[Array, Array]:
    """omega^2 (ascending, the rigid mode's set to 0) and the mass-normalised
    mode shapes (columns) of a full model's undamped pencil (K, M); each
    shape's sign makes its theta (rigid mode) or tip entry positive.

    Parameters
    ----------
    sys : LTI
        A full model (``flexquant.lti`` without ``modes``).

    Returns
    -------
    omega2 : numpy.ndarray
        The squared natural frequencies [rad^2/s^2].
    shapes : numpy.ndarray
        The mode shapes, one per column.
    """
    from scipy import linalg

    w2, phi = linalg.eigh(sys.stiffness, sys.mass)
    n1 = sys.mass.shape[0]
    # The rigid mode is e_theta exactly (K e_theta = 0); eigh returns it to rounding.
    w2[0] = 0.0
    phi[:, 0] = 0.0
    phi[n1 - 1, 0] = 1.0 / np.sqrt(sys.mass[n1 - 1, n1 - 1])
    per_node = 2 if "alpha_z_1" in sys.states else 1
    tip = n1 - 1 - per_node  # the deflection of node N, last beam unknown but its slope
    for k in range(n1):
        ref = phi[n1 - 1, k] if k == 0 else phi[tip, k]
        if ref < 0:
            phi[:, k] *= -1
    return np.maximum(w2, 0.0), phi


def modal_damping(sys: LTI) -> tuple[Array, Array]:
    """The flexible modes' omega [rad/s] and damping ratios
    zeta_k = (phi_k^T C phi_k) / (2 omega_k) of a full model (the diagonal of
    the modal damping; its off-diagonal terms shift the poles at second
    order only).

    Parameters
    ----------
    sys : LTI
        A full model (``flexquant.lti`` without ``modes``).

    Returns
    -------
    omega : numpy.ndarray
        The flexible modes' natural frequencies [rad/s].
    zeta : numpy.ndarray
        Their damping ratios.
    """
    w2, phi = modal_basis(sys)
    cm = phi.T @ sys.damping @ phi
    w = np.sqrt(w2[1:])
    return w, np.diag(cm)[1:] / (2 * w)


def _truncate(full: LTI, n: int, correct: bool) -> LTI:
    w2, phi = modal_basis(full)
    n1 = full.mass.shape[0]
    keep, drop = phi[:, : n + 1], phi[:, n + 1 :]
    r = n + 1
    cm = keep.T @ full.damping @ keep
    km = np.diag(w2[: n + 1])
    fm = keep.T @ full.forces
    a = np.zeros((2 * r, 2 * r))
    a[:r, r:] = np.eye(r)
    a[r:, :r] = -km
    a[r:, r:] = -cm
    b = np.zeros((2 * r, fm.shape[1]))
    b[r:] = fm
    cp, cv = full.c[:, :n1], full.c[:, n1:]
    c = np.hstack([cp @ keep, cv @ keep])
    # The dropped modes answer a slow input quasi-statically: eta_k = f_k / omega_k^2.
    residual = cp @ (drop / w2[n + 1 :]) @ (drop.T @ full.forces)
    d = full.d + (residual if correct else 0.0)
    names = [f"eta_{k}" for k in range(r)]
    return LTI(
        a=a,
        b=b,
        c=c,
        d=d,
        states=(*names, *(f"eta_dot_{k}" for k in range(r))),
        inputs=full.inputs,
        outputs=full.outputs,
        mass=np.eye(r),
        damping=cm,
        stiffness=km,
        forces=fm,
        static_residual=residual,
        frequencies=np.sqrt(w2[: n + 1]),
    )


__all__ = ["LTI", "lti", "modal_basis", "modal_damping"]
