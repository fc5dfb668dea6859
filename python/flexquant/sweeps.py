"""Monte Carlo and grid sweeps of a scenario's parameters.

:func:`sweep` runs one scenario many times with parameters at dotted paths
(``"controller.kp"``, ``"dead_zone.l1"``, ``"plant.EI"``, ``"controller.mu.3"``,
...) drawn from distributions or taken from grid axes, and returns one
DataFrame row per sample with the Table I metrics and a status. Runs go in
chunks to the Rust core's batch runner (``_core.simulate_batch``, GIL
released, parallel over ``threads``), or to a dask.distributed cluster.

Space specs::

    {"controller.kp": ("uniform", 10, 30),      # random axes: n draws per grid point
     "plant.EI": ("normal", 0.157, 0.01),
     "controller.mu.3": ("loguniform", 1e-3, 1.0),
     "quantizer.eps": ("choice", [0.3, 0.5, 0.7]),
     "controller.kd": [2.0, 5.0, 8.0]}          # a list: a grid axis (Cartesian product)

Seeding: sample ``i`` takes its random values from
``np.random.default_rng(np.random.SeedSequence([seed, i]))``, so a sample's
values do not depend on chunking, thread count or backend. With
``method="lhs"`` one Latin hypercube of ``n`` points is drawn from ``seed``
(scipy.stats.qmc) and mapped through each distribution's inverse CDF; every
grid point sees the same design (common random numbers across the grid).

Sample order: ``sample = grid_point * n + replicate``, grid points in
``itertools.product`` order of the grid axes as listed in ``space``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from . import _core
from .config import Scenario
from .errors import InvalidParameterError, OutOfMemoryError, invalid
from .files import why
from .io import FRAMES
from .metrics import SETTLE_BAND, STEADY_WINDOW_S, TABLE1_KEYS, check_number
from .schema import set_paths

if TYPE_CHECKING:
    import pandas as pd

#: Distribution kinds accepted in a space spec.
DISTRIBUTIONS = ("uniform", "normal", "loguniform", "choice")
#: Result statuses.
STATUSES = ("ok", "diverged", "invalid", "failed", "cancelled")
METRICS = TABLE1_KEYS
#: Most samples one sweep runs. Without ``out=`` every sample's parameters
#: and result are held in memory until the frame is built, about 1.6 kB each
#: (measured with tracemalloc on a one-axis sweep): 10**6 samples keep that
#: near 2 GB. Streamed (``out=``), the rows go to the file as they finish,
#: but the frame returned still holds every row (about 0.1 kB each, read
#: back from the file), and the design is drawn up front (a Latin
#: hypercube holds n x axes floats). A larger study is several sweeps with
#: different seeds.
MAX_SAMPLES = 10**6
_TRAJ = ("t", "theta", "tip")

__all__ = [
    "DISTRIBUTIONS",
    "ENGINES",
    "MAX_SAMPLES",
    "STREAM_ROWS",
    "StreamError",
    "METRICS",
    "STATUSES",
    "Axis",
    "SWEEP_FORMATS",
    "keep_rows",
    "load_frame",
    "load_parquet",
    "parse_space",
    "save_frame",
    "save_parquet",
    "summary",
    "sweep",
]

# ------------------------------------------------------------------- space


class Axis:
    """One parsed axis of a space: ``kind`` is "grid" or a distribution name.

    Parameters
    ----------
    path : str
        The dotted path of the field the axis sets (``"controller.kp"``).
    kind : str
        ``"grid"`` for a list of values, else the distribution's name
        (one of :data:`DISTRIBUTIONS`).
    params : tuple of float, optional
        The distribution's parameters, in the order the space gave them.
    values : list, optional
        The values of a grid or a ``"choice"`` axis.
    """

    __slots__ = ("path", "kind", "params", "values")

    def __init__(
        self,
        path: str,
        kind: str,
        params: tuple[float, ...] = (),
        values: list[Any] | None = None,
    ) -> None:
        self.path = path
        self.kind = kind
        self.params = params
        self.values = values

    def _values(self) -> list[Any]:
        """The values of a grid or "choice" axis."""
        if self.values is None:
            raise TypeError(f"axis {self.path!r} ({self.kind}) has no values")
        return self.values

    @property
    def is_grid(self) -> bool:
        return self.kind == "grid"

    def representatives(self) -> list[Any]:
        """Values to try when checking that the path exists."""
        if self.kind in ("grid", "choice"):
            return list(self._values())
        a, b = self.params
        if self.kind == "loguniform":  # lo > 0 here; the other kinds may straddle 0
            return [math.sqrt(a * b)]
        return [0.5 * (a + b) if self.kind == "uniform" else a]

    def draw(self, rng: np.random.Generator) -> Any:
        a, b = self.params if self.params else (0.0, 0.0)
        if self.kind == "uniform":
            return float(rng.uniform(a, b))
        if self.kind == "normal":
            return float(rng.normal(a, b))
        if self.kind == "loguniform":
            return float(math.exp(rng.uniform(math.log(a), math.log(b))))
        values = self._values()
        return _plain(values[int(rng.integers(len(values)))])

    def ppf(self, u: float) -> Any:
        """Inverse CDF at u in [0, 1) (for Latin hypercube designs)."""
        a, b = self.params if self.params else (0.0, 0.0)
        if self.kind == "uniform":
            return float(a + (b - a) * u)
        if self.kind == "normal":
            from scipy.stats import norm

            return float(norm.ppf(u, loc=a, scale=b))
        if self.kind == "loguniform":
            return float(math.exp(math.log(a) + (math.log(b) - math.log(a)) * u))
        values = self._values()
        k = min(int(math.floor(u * len(values))), len(values) - 1)
        return _plain(values[k])

    def to_json(self) -> dict[str, Any]:
        if self.kind in ("grid", "choice"):
            return {"kind": self.kind, "values": [_plain(v) for v in self._values()]}
        return {"kind": self.kind, "params": list(self.params)}

    def __repr__(self) -> str:
        return f"Axis({self.path!r}, {self.kind!r}, {self.params or self._values()!r})"


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def _bad(path: str, why: str) -> InvalidParameterError:
    name = path if isinstance(path, str) and path else f"space[{path!r}]"
    return invalid(name, None, f"in the sweep's space: {why}")


def _number(path: str, x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise _bad(path, f"{what} must be a number, got {x!r}")
    value = float(x)
    if not math.isfinite(value):
        raise _bad(path, f"{what} must be finite, got {value!r}")
    return value


def _unknown_distribution(kind: Any) -> str:
    """The message of an unknown distribution, with the nearest name if any."""
    import difflib

    near = (
        difflib.get_close_matches(kind, DISTRIBUTIONS, n=1, cutoff=0.6)
        if isinstance(kind, str)
        else []
    )
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return f"unknown distribution {kind!r}{hint}: one of {', '.join(DISTRIBUTIONS)}"


def _parse_axis(path: Any, spec: Any) -> Axis:
    if not isinstance(path, str) or not path:
        raise _bad(path, "the key must be a non-empty dotted path string")
    if isinstance(spec, Mapping):  # the JSON form stored in df.attrs["space"]
        kind = spec.get("kind")
        if kind in ("grid", "choice"):
            spec = list(spec.get("values", [])) if kind == "grid" else ("choice", spec["values"])
        elif kind in DISTRIBUTIONS:
            spec = (kind, *spec.get("params", ()))
        else:
            raise _bad(path, _unknown_distribution(kind))
    if isinstance(spec, np.ndarray | range):
        spec = list(spec)
    if isinstance(spec, list):
        if not spec:
            raise _bad(path, "a grid axis needs at least one value")
        values = [_plain(v) for v in spec]
        _check_grid_values(path, values)
        return Axis(path, "grid", values=values)
    if not isinstance(spec, tuple) or not spec:
        raise _bad(
            path,
            f"expected a list (grid axis) or a tuple (distribution, ...), got {spec!r}",
        )
    kind = spec[0]
    if kind not in DISTRIBUTIONS:
        raise _bad(path, _unknown_distribution(kind))
    if kind == "choice":
        if (
            len(spec) != 2
            or not isinstance(spec[1], Sequence | np.ndarray)
            or isinstance(spec[1], str)
        ):
            raise _bad(path, "expected ('choice', [values])")
        values = [_plain(v) for v in spec[1]]
        if not values:
            raise _bad(path, "'choice' needs at least one value")
        _check_grid_values(path, values, "'choice'")
        return Axis(path, "choice", values=values)
    if len(spec) != 3:
        names = {"uniform": "lo, hi", "normal": "mean, sd", "loguniform": "lo, hi"}[kind]
        raise _bad(path, f"expected ({kind!r}, {names}), got {len(spec)} entries")
    a = _number(path, spec[1], "the first parameter")
    b = _number(path, spec[2], "the second parameter")
    if kind in ("uniform", "loguniform") and not a < b:
        raise _bad(path, f"{kind} needs lo < hi, got lo = {a!r}, hi = {b!r}")
    if kind == "loguniform" and not a > 0:
        raise _bad(path, f"loguniform needs lo > 0, got {a!r}")
    if kind == "normal" and not b > 0:
        raise _bad(path, f"normal needs sd > 0, got {b!r}")
    return Axis(path, kind, params=(a, b))


def _value_type(v: Any) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int | float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, Mapping):
        return "table"
    if isinstance(v, list | tuple):
        return "list"
    return type(v).__name__


def _check_grid_values(path: str, values: list[Any], what: str = "a grid axis") -> None:
    """Refuses a list that mixes kinds of values: ``["unifrom", 0.14, 0.17]``
    (a misspelt distribution is never a grid) or ``["abc", 0.4]``. Each
    sample's value must be of the field's one type, and a sweep's column of
    one type (a Parquet or CSV file holds nothing else)."""
    kinds = [_value_type(v) for v in values]
    if len(set(kinds)) <= 1:
        return
    head = values[0]
    if isinstance(head, str) and all(k == "number" for k in kinds[1:]):
        raise _bad(
            path,
            f'{_unknown_distribution(head)}, e.g. ["uniform", lo, hi]; a grid axis lists '
            "values of one type, e.g. [0.14, 0.17]",
        )
    mixed = ", ".join(f"{v!r} ({k})" for v, k in zip(values, kinds, strict=True))
    raise _bad(path, f"{what} lists values of one type, got {mixed}")


def parse_space(space: Mapping[str, Any], scenario: Scenario | None = None) -> list[Axis]:
    """Parses and validates a space spec; with ``scenario``, also checks every
    path by applying it once (any representative value accepted by the
    scenario's structure will do).

    Parameters
    ----------
    space : mapping
        Dotted path to a list of values (a grid) or to a distribution,
        ``(name, *params)``, as :func:`~flexquant.sweep` takes it.
    scenario : Scenario, optional
        The scenario the paths must exist in.

    Returns
    -------
    list of Axis

    Raises
    ------
    InvalidParameterError
        Naming the path of the first axis that is wrong.
    """
    if not isinstance(space, Mapping):
        raise invalid(
            "space", None, f"must be a mapping of dotted paths, got {type(space).__name__}"
        )
    axes = [_parse_axis(p, s) for p, s in space.items()]
    _check_overlaps(axes)
    if scenario is not None:
        for ax in axes:
            _check_axis_values(scenario, ax)
    return axes


def _check_axis_values(scenario: Scenario, ax: Axis) -> None:
    """Every value of a grid or choice axis, and a representative of a
    distribution, set on the scenario (types and paths; the allowed ranges
    are each sample's, reported in its row). A continuous distribution on an
    integer field is refused naming the forms that fit."""
    for v in ax.representatives():
        try:
            set_paths(scenario, {ax.path: v})
        except (InvalidParameterError, TypeError, ValueError) as e:
            if ax.kind in ("uniform", "normal", "loguniform") and _takes_integers(scenario, ax):
                raise _bad(
                    ax.path,
                    f"takes integers, which a {ax.kind} distribution does not draw; give a "
                    'grid axis [16, 32, 64] or ["choice", [16, 32, 64]]',
                ) from e
            raise invalid(ax.path, None, f"in the sweep's space: {e}") from e


def _takes_integers(scenario: Scenario, ax: Axis) -> bool:
    """Whether the field at the axis' path accepts an integer where the
    drawn float was refused."""
    try:
        set_paths(scenario, {ax.path: int(round(ax.representatives()[0]))})
    except (InvalidParameterError, TypeError, ValueError):
        return False
    return True


def _field_of(path: str) -> tuple[str, ...]:
    """The field a dotted path sets, spelled one way: indices as plain
    integers ("01" is "1"), and "x.kind" as "x" (it replaces all of x)."""
    parts = [str(int(p)) if p.isdigit() else p for p in path.split(".")]
    if parts and parts[-1] == "kind":
        parts = parts[:-1]
    return tuple(parts)


def _check_overlaps(axes: list[Axis]) -> None:
    """Refuses two axes that set the same field (``disturbance.amplitudes.1``
    and ``disturbance.amplitudes.01``), and an axis that replaces a whole
    component or sequence after an axis inside it, which it would overwrite:
    each row must report the values that ran."""
    seen: list[tuple[tuple[str, ...], str]] = []
    for ax in axes:
        field = _field_of(ax.path)
        for other_field, other in seen:
            if field == other_field:
                raise _bad(ax.path, f"sets the same field as `{other}`; give each field once")
            if other_field[: len(field)] == field:
                raise _bad(
                    ax.path,
                    f"replaces `{other}`, listed before it, so `{other}` would not run as "
                    f"reported; list `{ax.path}` first",
                )
        seen.append((field, ax.path))


class _Design:
    """Maps a sample index to its parameter values."""

    def __init__(self, axes: list[Axis], n: int | None, seed: int, method: str):
        self.axes = axes
        self.grid_axes = [a for a in axes if a.is_grid]
        self.rand_axes = [a for a in axes if not a.is_grid]
        if method not in ("random", "lhs"):
            raise invalid("method", repr(method), "one of 'random', 'lhs'")
        if n is None:
            if self.rand_axes:
                raise invalid(
                    "n",
                    None,
                    "required when the space has random axes "
                    f"({', '.join(a.path for a in self.rand_axes)})",
                )
            n = 1
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise invalid("n", repr(n), "must be a positive integer")
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise invalid("seed", repr(seed), "must be a non-negative integer")
        self.n = int(n)
        self.seed = int(seed)
        self.method = method
        size = math.prod(len(a._values()) for a in self.grid_axes) * self.n
        if size > MAX_SAMPLES:
            shape = " x ".join(str(len(a._values())) for a in self.grid_axes)
            raise invalid(
                "n",
                repr(n),
                f"the sweep would run {size} samples ({shape + ' grid points x ' if shape else ''}"
                f"n = {self.n}), above the limit of {MAX_SAMPLES}: every sample's row is in "
                "the frame returned (and, unless streamed with out=, in memory as the sweep "
                "runs, about 1.6 kB each); run several sweeps with different seeds",
            )
        self.grid_points = list(itertools.product(*(a._values() for a in self.grid_axes)))
        self.size = len(self.grid_points) * self.n
        self.lhs: npt.NDArray[np.float64] | None = None
        if method == "lhs" and self.rand_axes:
            from scipy.stats import qmc

            self.lhs = qmc.LatinHypercube(d=len(self.rand_axes), seed=self.seed).random(self.n)

    def values(self, i: int) -> dict[str, Any]:
        g, r = divmod(i, self.n)
        out: dict[str, Any] = dict(
            zip((a.path for a in self.grid_axes), self.grid_points[g], strict=True)
        )
        if self.rand_axes:
            if self.lhs is not None:
                drawn = [a.ppf(float(u)) for a, u in zip(self.rand_axes, self.lhs[r], strict=True)]
            else:
                rng = np.random.default_rng(np.random.SeedSequence([self.seed, i]))
                drawn = [a.draw(rng) for a in self.rand_axes]
            out.update(zip((a.path for a in self.rand_axes), drawn, strict=True))
        return {a.path: out[a.path] for a in self.axes}


# ------------------------------------------------------------------ running


#: The batch engines of :func:`sweep` (``engine=``).
ENGINES = ("dense", "modal")


def _nan_result(status: str, reason: str, t_div: float = math.nan) -> dict[str, Any]:
    out: dict[str, Any] = {k: math.nan for k in METRICS}
    out.update(status=status, reason=reason, t_diverged=t_div)
    return out


def _run_chunk(
    configs: list[dict[str, Any]],
    settle_band: float,
    steady_window_s: float,
    keep_trajectory: bool,
    engine: str,
    threads: int | None,
) -> list[dict[str, Any]]:
    """Runs one chunk of config dicts in the Rust batch (in-process or as a dask task)."""
    return _core.simulate_batch(
        configs,
        settle_band=settle_band,
        steady_window_s=steady_window_s,
        keep_trajectory=keep_trajectory,
        threads=threads,
        engine=engine,
    )


def noise_seed(seed: int, i: int) -> int:
    """The sensor-noise seed of sample ``i`` of a sweep seeded ``seed``: a
    sweep of a scenario with sensors gives each sample its own noise
    realisation (unless ``sensors.seed`` is an axis of the space), from
    ``SeedSequence([seed, i, 1])``, a stream apart from the sample's parameter
    draws. ``scenario.set("sensors.seed", noise_seed(seed, i))`` rebuilds
    the sample's run."""
    state = np.random.SeedSequence([seed, i, 1]).generate_state(1, np.uint64)
    return int(state[0])


class _Template:
    """Sample configs built from the base scenario's core dict by setting the
    axes' leaves in it, which gives the dict ``set_paths(sc, values).to_core()``
    gives, in a fraction of the time (building each sample's scenario costs
    about a millisecond, as much as a modal run; the runs are parallel, this
    is not). Applies when every axis is a number at a plain numeric leaf of
    the base's dict (not ``n_nodes`` or ``plant.L``, which move the grid the
    nodal profiles are evaluated on, nor a ``kind``); otherwise, or when a
    sample's dict differs from the full build's (checked on the first sample
    of every chunk), the sweep builds every sample in full."""

    #: Paths whose change re-evaluates nodal profiles on another grid.
    GRID_PATHS = frozenset({"n_nodes", "plant.L"})

    def __init__(self, sc: Scenario, paths: Sequence[str]) -> None:
        self.base: dict[str, Any] | None = None
        self.keys: list[list[str | int]] = []
        if any(p in self.GRID_PATHS for p in paths):
            return
        try:
            base = sc.to_core()
        except Exception:
            return
        for path in paths:
            keys: list[str | int] = []
            node: Any = base
            for part in path.split("."):
                if isinstance(node, dict) and part in node and part != "kind":
                    keys.append(part)
                    node = node[part]
                elif isinstance(node, list) and part.isdigit() and 1 <= int(part) <= len(node):
                    keys.append(int(part) - 1)
                    node = node[int(part) - 1]
                else:
                    return
            if isinstance(node, bool) or not isinstance(node, float | int):
                return
            self.keys.append(keys)
        self.base = base

    def build(self, values: Mapping[str, Any]) -> dict[str, Any] | None:
        """The sample's core dict, or None where the template does not apply."""
        if self.base is None:
            return None
        out = dict(self.base)
        for keys, value in zip(self.keys, values.values(), strict=True):
            leaf: Any = _leaf(self.base, keys)
            if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
                return None
            if isinstance(leaf, float):
                value = float(value)
            elif isinstance(value, int | np.integer):
                value = int(value)
            else:
                return None
            node: Any = out
            for k in keys[:-1]:
                child = node[k]
                child = dict(child) if isinstance(child, dict) else list(child)
                node[k] = child
                node = child
            node[keys[-1]] = value
        return out


def _same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    try:
        return bool(a == b)
    except ValueError:  # arrays inside: not compared, taken as different
        return False


def _leaf(node: Any, keys: Sequence[str | int]) -> Any:
    for k in keys:
        node = node[k]
    return node


def _build_chunk(
    sc: Scenario, design: _Design, indices: range, template: _Template | None = None
) -> tuple[list[dict[str, Any]], list[int], dict[int, dict[str, Any]], dict[int, dict[str, Any]]]:
    """Configs for the buildable samples of a chunk, their sample indices, the
    parameter values of every sample, and the invalid ones' results."""
    configs: list[dict[str, Any]] = []
    ids: list[int] = []
    params: dict[int, dict[str, Any]] = {}
    refused: dict[int, dict[str, Any]] = {}
    for pos, i in enumerate(indices):
        vals = design.values(i)
        params[i] = vals
        cfg = template.build(vals) if template is not None else None
        if cfg is None or pos == 0:
            try:
                full = set_paths(sc, vals).to_core()
            except Exception as e:  # a sample that cannot be built is a result, not an abort
                refused[i] = _nan_result("invalid", str(e))
                continue
            if cfg is not None and template is not None and not _same(cfg, full):
                template.base = None  # not the same dict: build every sample in full
            cfg = full
        if cfg.get("sensors") is not None and "sensors.seed" not in vals:
            cfg["sensors"] = dict(cfg["sensors"], seed=noise_seed(design.seed, i))
        configs.append(cfg)
        ids.append(i)
    return configs, ids, params, refused


def _take(results: list[dict[str, Any]], ids: list[int], out: dict[int, dict[str, Any]]) -> None:
    if len(results) != len(ids):
        raise RuntimeError(f"batch returned {len(results)} results for {len(ids)} configs")
    for pos, r in enumerate(results):
        k = int(r.get("index", pos))
        if not 0 <= k < len(ids):
            raise RuntimeError(f"batch result index {k} out of range")
        i = ids[k]
        if i in out:
            raise RuntimeError(f"sample {i} returned twice")
        out[i] = r


def sweep(
    scenario: Scenario,
    space: Mapping[str, Any],
    n: int | None = None,
    seed: int = 0,
    method: str = "random",
    chunk_size: int = 64,
    client: Any = None,
    threads: int | None = None,
    processes: int | None = None,
    keep_trajectory: bool = False,
    certify: bool = False,
    progress: bool = True,
    settle_band: float = SETTLE_BAND,
    steady_window_s: float = STEADY_WINDOW_S,
    engine: str = "dense",
    out: str | os.PathLike[str] | None = None,
) -> pd.DataFrame:
    """Runs ``scenario`` over a parameter space; returns a pandas DataFrame.

    Parameters
    ----------
    scenario : Scenario
        The base scenario; each sample changes the paths in ``space``.
    space : mapping
        Dotted path -> ``("uniform", lo, hi)``, ``("normal", mean, sd)``,
        ``("loguniform", lo, hi)`` (lo > 0), ``("choice", [values])`` or a list
        (grid axis). Grid axes form a Cartesian product; random axes are drawn
        ``n`` times per grid point.
    n : int, optional
        Draws per grid point (required with random axes; default 1 otherwise).
    seed : int
        One seed for the sweep (see the module docstring).
    method : "random" or "lhs"
        Independent draws or a Latin hypercube for the random axes.
    chunk_size : int
        Configs per call of the batch runner (per dask task).
    client : dask.distributed.Client or str, optional
        Runs the chunks as dask tasks (retries=2); a string is a scheduler address.
    threads : int, optional
        Threads per batch (None: the core's default in-process, 1 per dask task).
    processes : int, optional
        For a :class:`~flexquant.PythonController`: run the chunks in this
        many worker processes (the law shipped with cloudpickle); None runs
        them one after another in this process. With ``client`` the chunks
        go to dask workers instead. Either way every sample runs as
        :func:`flexquant.simulate` runs it, so the results are those of a
        serial loop, bit for bit. A law that cannot be pickled is refused
        naming ``controller.law``. Core controllers (expression laws among
        them) run in the Rust batch and take ``threads`` instead.
    keep_trajectory : bool
        Adds "t", "theta", "tip" array columns.
    certify : bool
        Adds the columns "certified" (Theorem 1's conditions hold for some
        sigma_1..sigma_7, decided in closed form by
        :func:`flexquant.stability.certifiable`), "certify_limit" (the
        limiting condition) and "certify_margin" (its relative margin). The
        base scenario's controller must be the proposed one. Costs microseconds
        per sample; computed in this process from the sample's scenario.
        Samples a Ctrl-C stopped the pass before are uncertified with
        "certify_limit" = "not computed: interrupted".
    progress : bool
        A tqdm bar over samples.
    settle_band, steady_window_s : float
        Metric settings, as in :func:`flexquant.metrics.step_metrics`.
    engine : "dense" or "modal"
        ``"dense"``: every sample as :func:`flexquant.simulate` runs it, bit
        for bit. ``"modal"``: the exponential scheme's step taken in the
        plant's eigenbasis, with the disturbance's forcing shared by the
        samples of one plant (the exponential scheme, a plant with a sound
        eigenbasis; other samples run the dense path; a drive's back-EMF
        goes into the basis, and a sampled loop's holds are stepped in one
        where the drive stays affine). About 3x the
        throughput on the paper's preset when the samples share the plant
        (about 1.4x when each has its own: the set-up is per plant; 5x on
        the Quanser-like digital PID; see benches/README.md for the rig's);
        its rows differ from the single run's
        by a few 1e-6 of max |tip| in the continuous-time loop, by up to
        1e-3 of the metrics in a quantized digital loop (ARCHITECTURE.md,
        "The modal sweep engine"). A
        sample's row depends on neither the chunk it runs in, the thread
        count nor dask.
    out : path, optional
        A ``.parquet`` file the rows are streamed to as the chunks finish,
        :data:`STREAM_ROWS` at a time (one row group each), so that the rows
        are not held in memory as the sweep runs; the file is written under
        a temporary name and takes its name when the sweep ends, also on a
        Ctrl-C (then with ``attrs["interrupted"] = True``) or an error (the
        rows that finished, ``attrs["error"]``). The frame returned is read
        back from it (columnar, in sample order). ``df.attrs`` are in the
        file's metadata, as :func:`save_parquet` writes them.

    Returns
    -------
    DataFrame with "sample", one column per path, the six Table I metrics,
    "status", "reason", "t_diverged", in sample order. ``df.attrs`` holds the
    space (JSON form), seed, n, method, metric settings, the scenario (when
    it can be written) and ``interrupted``. On Ctrl-C the finished samples
    (runs, and samples refused as invalid) are returned with
    ``attrs["interrupted"] = True`` and a warning.

    Two axes may not set the same field (``"controller.mu.1"`` and
    ``"controller.mu.01"``), and an axis replacing a component or a sequence
    (``"disturbance"``, ``"controller.kind"``) must come before the axes
    inside it. At most :data:`MAX_SAMPLES` samples (grid points times ``n``)
    run in one sweep.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a flexquant.Scenario, got {type(scenario).__name__}")
    if not isinstance(certify, bool | np.bool_):
        raise invalid("certify", repr(certify), "must be True or False")
    if certify:
        from .config import ProposedController

        if not isinstance(scenario.controller, ProposedController):
            raise invalid(
                "certify",
                None,
                "the certificate (Theorem 1) covers the proposed controller; the scenario's is "
                f"{type(scenario.controller).__name__}",
            )
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise invalid("chunk_size", repr(chunk_size), "must be a positive integer")
    for flag_name, flag in (("keep_trajectory", keep_trajectory), ("progress", progress)):
        if not isinstance(flag, bool | np.bool_):
            raise invalid(flag_name, repr(flag), "must be True or False")
    check_number("settle_band", settle_band)
    check_number("steady_window_s", steady_window_s)
    if not isinstance(engine, str) or engine not in ENGINES:
        raise invalid("engine", repr(engine), f"must be one of {', '.join(map(repr, ENGINES))}")
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise invalid("threads", repr(threads), "must be a positive integer or None")
    from .config import PythonController

    python_law = isinstance(scenario.controller, PythonController)
    if processes is not None:
        if isinstance(processes, bool) or not isinstance(processes, int) or processes < 1:
            raise invalid("processes", repr(processes), "must be a positive integer or None")
        if not python_law:
            raise invalid(
                "processes",
                repr(processes),
                "applies to a PythonController; core controllers run in the Rust batch "
                "(use threads)",
            )
    if python_law and (processes is not None or client is not None):
        _check_shippable(scenario.controller)
    # An empty batch: the core checks the metric settings before anything runs
    # (a dask run would otherwise report them in every sample's status).
    _core.simulate_batch(
        [], settle_band=settle_band, steady_window_s=steady_window_s, engine=engine
    )
    axes = parse_space(space, scenario)
    design = _Design(axes, n, seed, method)
    if keep_trajectory:
        _check_trajectory_memory(scenario, design.size)
    run_args = (float(settle_band), float(steady_window_s), bool(keep_trajectory), engine)

    # The frame is built after the runs, also after a Ctrl-C: import pandas now,
    # so that the answer to an interrupt does not wait for its first import
    # (~0.3 s, several times that on a loaded machine).
    import pandas  # noqa: F401
    from tqdm.auto import tqdm

    params: dict[int, dict[str, Any]] = {}
    results: dict[int, dict[str, Any]] = {}
    attrs: dict[str, Any] = dict(
        space={a.path: a.to_json() for a in axes},
        n=design.n,
        seed=design.seed,
        method=method,
        settle_band=float(settle_band),
        steady_window_s=float(steady_window_s),
        n_samples=design.size,
        engine=engine,
    )
    try:
        attrs["scenario"] = json.loads(json.dumps(scenario.to_dict()))
    except Exception:  # a scenario with callables or non-JSON values is left out
        pass
    stream = None
    if out is not None:
        if FRAMES.check(out, "out").ext != ".parquet":
            raise invalid("out", repr(str(out)), "rows are streamed to a .parquet file")
        cert = scenario if certify else None
        try:
            stream = _Stream(out, axes, params, results, keep_trajectory, cert, attrs)
        except OSError as e:
            raise StreamError(f"cannot write {str(out)!r}: {why(e)}") from e
    bar = tqdm(total=design.size, desc="sweep", unit="run", disable=not progress)
    # The runners update the progress after each chunk; a stream also writes.
    sink: Any = bar
    if stream is not None:
        stream.bar = bar
        sink = stream
    chunks = [range(s, min(s + chunk_size, design.size)) for s in range(0, design.size, chunk_size)]
    interrupted = False
    try:
        if python_law:
            # A Python law runs on its own path; the engine is the core's.
            interrupted = _run_python(
                scenario, design, chunks, run_args[:3], processes, client, params, results, sink
            )
        elif client is None:
            interrupted = _run_local(
                scenario, design, chunks, run_args, threads, params, results, sink
            )
        else:
            interrupted = _run_dask(
                scenario, design, chunks, run_args, threads, client, params, results, sink
            )
    except BaseException as e:
        if stream is not None:  # the rows that finished stay in the file
            stream.close(interrupted=True, error=f"{type(e).__name__}: {e}")
        raise
    finally:
        bar.close()

    if stream is not None:
        interrupted = stream.close(interrupted)
        if stream.failed is not None:
            raise _stream_failed(stream, out) from stream.failed
        done = stream.count
    else:
        done = len(results)
    if not interrupted and done != design.size:
        raise RuntimeError(f"sweep lost {design.size - done} of {design.size} samples")
    if stream is not None and stream.frame is not None:
        read = stream.frame
        df = read.sort_values("sample", kind="stable", ignore_index=True)
        df.attrs = read.attrs
    else:
        df = _frame(axes, params, results, keep_trajectory)
        if certify and _add_certificate(df, scenario, params):
            interrupted = True
        df.attrs.update(attrs, interrupted=interrupted)
    if interrupted:
        warnings.warn(
            f"sweep interrupted: returning {len(df)} of {design.size} samples "
            "(df.attrs['interrupted'] = True)",
            RuntimeWarning,
            stacklevel=2,
        )
    return df


#: Rows per row group of a streamed sweep (``sweep(out=...)``): about 1-2 MB
#: of rows without trajectories.
STREAM_ROWS = 16384


class StreamError(OSError):
    """A streamed sweep's rows could not all be written to its file; the
    message says where each part of them is."""


class _Stream:
    """Writes a sweep's rows to Parquet as they finish. It stands in for the
    progress bar the runners update after each chunk: each update moves the
    finished rows (a result and its parameters) out of ``params`` and
    ``results`` and writes a row group once :data:`STREAM_ROWS` are waiting,
    so memory holds at most one group's rows. After a failed write it writes
    no more: the rows stay in memory, the runs go on, and :meth:`rest` gives
    what the file does not hold."""

    def __init__(
        self,
        path: Any,
        axes: list[Axis],
        params: dict[int, dict[str, Any]],
        results: dict[int, dict[str, Any]],
        keep_trajectory: bool,
        certify: Scenario | None,
        attrs: dict[str, Any],
    ) -> None:
        from .files import AtomicFile

        self.path = path
        self.axes, self.params, self.results = axes, params, results
        self.keep_trajectory, self.certify, self.attrs = keep_trajectory, certify, attrs
        self.bar: Any = None
        self.count = 0
        self.interrupted = False
        self.failed: BaseException | None = None
        self.lost = 0
        self.pending: tuple[dict[int, dict[str, Any]], dict[int, dict[str, Any]]] = ({}, {})
        self.writer: Any = None
        self.schema: Any = None
        #: Where the rows written before a failure went (the output keeps
        #: its previous content).
        self.partial: Path | None = None
        #: The rows written, read back from the file when it is complete.
        self.frame: pd.DataFrame | None = None
        self.file = AtomicFile(path)
        self.fh: Any = self.file.fh

    def update(self, n: int) -> None:
        self.bar.update(n)
        if self.failed is None:
            self._take()
            if len(self.pending[1]) >= STREAM_ROWS:
                self._write()

    def close(self, interrupted: bool, error: str | None = None) -> bool:
        """Writes the rows still waiting and the metadata, and gives the file
        its name; returns whether the sweep counts as interrupted."""
        if self.fh is None:
            return self.interrupted
        if self.failed is None:
            try:
                self._take()
                self._write()
            except KeyboardInterrupt:
                interrupted = True
        self.interrupted = self.interrupted or interrupted or self.failed is not None
        self.attrs["interrupted"] = self.interrupted
        if error is not None:
            self.attrs["error"] = error
        try:
            if self.writer is None:  # no row at all: an empty file with the columns
                self._open(self._table(_frame(self.axes, {}, {}, self.keep_trajectory)))
            meta = json.dumps(self.attrs, default=_json_default).encode()
            self.writer.add_key_value_metadata({_META_KEY: meta})
            self.writer.close()
        except Exception as e:  # the file cannot be finished: its rows are lost
            self.failed = self.failed or e
            self.lost, self.count = self.count, 0
            self.fh = None
            self.file.abort()
            return self.interrupted
        self.fh = None
        try:
            if self.failed is None:
                # The frame returned is read from this sweep's own file before
                # it takes its name: another writer of the same path cannot
                # hand its rows back.
                self.file.fh.flush()
                self.frame = load_parquet(self.file.tmp)
                self.file.commit()
            else:  # the output is left as it was; the rows written go beside it
                target = Path(self.path)
                self.partial = self.file.commit(target.with_name(f"{target.name}.written.parquet"))
        except Exception as e:
            self.file.abort()
            self.failed = self.failed or e
            self.lost, self.count = self.count, 0
        return self.interrupted

    def rest(self) -> pd.DataFrame:
        """The rows the file does not hold (after a failed write)."""
        self._take()
        p, r = self.pending
        df = _frame(self.axes, p, r, self.keep_trajectory)
        if self.certify is not None:
            _add_certificate(df, self.certify, p)
        df.attrs.update(self.attrs)
        return df

    def _take(self) -> None:
        p, r = self.pending
        for i in [i for i in self.results if i in self.params]:
            r[i] = self.results.pop(i)
            p[i] = self.params.pop(i)

    def _table(self, df: pd.DataFrame) -> Any:
        import pyarrow as pa

        return pa.Table.from_pandas(df, schema=self.schema, preserve_index=False)

    def _open(self, table: Any) -> None:
        import pyarrow.parquet as pq

        self.schema = table.schema
        self.writer = pq.ParquetWriter(self.fh, self.schema)

    def _write(self) -> None:
        p, r = self.pending
        if not r:
            return
        df = _frame(self.axes, p, r, self.keep_trajectory)
        stopped = self.certify is not None and _add_certificate(df, self.certify, p)
        try:
            table = self._table(df)
            if self.writer is None:
                self._open(table)
            self.writer.write_table(table)
        except Exception as e:  # no more writes; the rows stay here
            self.failed = e
            return
        self.count += len(r)
        self.pending = ({}, {})
        if stopped:  # a Ctrl-C during the certificates: the runner stops
            self.interrupted = True
            raise KeyboardInterrupt


#: Bytes a kept trajectory takes per recorded instant: t, theta and the tip as
#: float64, held by the core's result and again by the frame's arrays.
TRAJECTORY_BYTES_PER_INSTANT = 2 * 3 * 8


def _memory_available() -> int | None:
    """Bytes this process can still allocate: the physical memory available
    and, under an address-space limit (``ulimit -v``), what is left of it; None
    where neither is known."""
    limits = []
    try:
        limits.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm") as fh:
                used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            limits.append(max(soft - used, 0))
    except (ImportError, OSError, ValueError):
        pass
    return min(limits) if limits else None


def _check_trajectory_memory(scenario: Scenario, samples: int) -> None:
    """Refuses up front a sweep whose kept trajectories cannot fit in memory
    (estimated from the base scenario's recorded instants), instead of
    running until an allocation aborts the process and every row is lost."""
    # As a sweep runs each sample: without the profile and the works.
    instants = _core.recorded_instants(
        scenario.replace(store_profile=False, energy_balance=False).to_core()
    )
    need = samples * instants * TRAJECTORY_BYTES_PER_INSTANT
    have = _memory_available()
    if have is not None and need > have:
        raise OutOfMemoryError(
            f"keep_trajectory=True: the {samples} trajectories of {instants} instants would "
            f"take about {need / 2**30:.1f} GiB, and {have / 2**30:.1f} GiB can be allocated; "
            "raise the stride, shorten the horizon, run fewer samples, or keep the metrics "
            "only (keep_trajectory=False)",
            what="kept trajectories",
            bytes_needed=need,
            bytes_limit=have,
        )


def _stream_failed(stream: _Stream, out: Any) -> StreamError:
    """The error of a stream that could not write every row, with the rows
    it did not write kept beside the file (:func:`keep_rows`)."""
    rest = stream.rest()
    if stream.partial is not None:
        where = f"it is unchanged; the {stream.count} rows written are in {str(stream.partial)!r}"
    elif stream.lost:
        where = f"it is unchanged; the {stream.lost} rows written were lost with the temporary file"
    else:
        where = "it is unchanged"
    try:
        kept = (
            f"the other {len(rest)} were kept in {str(keep_rows(rest, out))!r} "
            "(flexquant.sweeps.load_parquet)"
        )
    except Exception as e2:
        kept = f"the other {len(rest)} could not be kept either ({e2})"
    reason = why(stream.failed) if stream.failed is not None else "unknown"
    return StreamError(f"cannot write {str(out)!r}: {reason}; {where}, {kept}")


def _run_local(
    sc: Scenario,
    design: _Design,
    chunks: list[range],
    run_args: tuple[float, float, bool, str],
    threads: int | None,
    params: dict[int, dict[str, Any]],
    results: dict[int, dict[str, Any]],
    bar: Any,
) -> bool:
    template = _Template(sc, [a.path for a in design.axes])
    try:
        for idx in chunks:
            configs, ids, p, refused = _build_chunk(sc, design, idx, template)
            got: dict[int, dict[str, Any]] = {}
            try:
                if configs:
                    _take(_run_chunk(configs, *run_args, threads), ids, got)
            except KeyboardInterrupt as exc:
                # keep the chunk's finished runs (the core marks the rest "cancelled")
                partial = getattr(exc, "partial", None) or []
                part: dict[int, dict[str, Any]] = {}
                if len(partial) == len(ids):
                    _take(partial, ids, part)
                for i, r in part.items():
                    if r.get("status") != "cancelled":
                        params[i] = p[i]
                        results[i] = r
                for i, r in refused.items():  # rejected while the chunk was built: final
                    params[i] = p[i]
                    results[i] = r
                raise
            params.update(p)
            results.update(refused)
            results.update(got)
            bar.update(len(idx))
    except KeyboardInterrupt:
        return True
    return False


def _check_shippable(ctl: Any) -> None:
    """A Python law must survive cloudpickle to run in other processes."""
    try:
        import cloudpickle
    except ImportError as e:
        raise invalid(
            "processes",
            "(given)",
            "a Python law is shipped to workers with cloudpickle: pip install flexquant[processes]",
        ) from e

    try:
        cloudpickle.loads(cloudpickle.dumps(ctl))
    except Exception as e:
        raise invalid(
            "controller.law",
            repr(ctl.law),
            f"cannot be shipped to worker processes with cloudpickle ({type(e).__name__}: {e}); "
            "sweep it with processes=None and no client (in this process)",
        ) from e


def _python_sample(
    sc: Scenario, settle_band: float, steady_window_s: float, keep_trajectory: bool
) -> dict[str, Any]:
    """One sample of a Python law, with the statuses and reasons of the
    core's batch."""
    from .errors import DivergedError
    from .metrics import step_metrics
    from .simulate import simulate

    out: dict[str, Any]
    res = None
    try:
        res = simulate(sc.replace(store_profile=False, energy_balance=False))
    except InvalidParameterError as e:
        return _nan_result("invalid", str(e))
    except DivergedError as e:
        t = float(getattr(e, "t", math.nan))
        out = _nan_result("diverged", f"simulation diverged at t = {t:.6f} s", t)
        res = getattr(e, "partial", None)
    except Exception as e:  # the law failed: the sample's status, not an abort
        out = _nan_result("failed", f"{type(e).__name__}: {e}")
        res = getattr(e, "partial", None)
    else:
        out = {"status": "ok", "reason": "", "t_diverged": math.nan}
        out.update(
            step_metrics(
                res.t,
                res.theta,
                res.tip,
                sc.theta_d,
                settle_band=settle_band,
                steady_window_s=steady_window_s,
            )
        )
    if keep_trajectory:
        empty = np.zeros(0)
        out.update(
            t=res.t if res is not None else empty,
            theta=res.theta if res is not None else empty,
            tip=res.tip if res is not None else empty,
        )
    return out


def _python_chunk(payload: Any, run_args: tuple[float, float, bool]) -> list[dict[str, Any]]:
    """Runs the scenarios of a chunk (a list, or cloudpickle bytes of one)
    one after another; results in the order of the list."""
    if isinstance(payload, bytes):
        import cloudpickle

        payload = cloudpickle.loads(payload)
    out = []
    for k, sc in enumerate(payload):
        r = _python_sample(sc, *run_args)
        r["index"] = k
        out.append(r)
    return out


def _run_python(
    sc: Scenario,
    design: _Design,
    chunks: list[range],
    run_args: tuple[float, float, bool],
    processes: int | None,
    client: Any,
    params: dict[int, dict[str, Any]],
    results: dict[int, dict[str, Any]],
    bar: Any,
) -> bool:
    """The sweep of a Python law: chunks of scenarios run serially here, in
    worker processes, or as dask tasks."""
    built = []
    for idx in chunks:
        scenarios: list[Scenario] = []
        ids: list[int] = []
        for i in idx:
            vals = design.values(i)
            params[i] = vals
            try:
                scenarios.append(set_paths(sc, vals))
                ids.append(i)
            except Exception as e:  # a sample that cannot be built is a result
                results[i] = _nan_result("invalid", str(e))
        built.append((scenarios, ids, len(idx)))
    if processes is None and client is None:
        try:
            for scenarios, ids, size in built:
                _take(_python_chunk(scenarios, run_args), ids, results)
                bar.update(size)
        except KeyboardInterrupt:
            return True
        return False
    import cloudpickle

    own = isinstance(client, str)
    pool: Any = None
    if client is None:
        import concurrent.futures
        import multiprocessing

        # spawn: the workers start clean (no copy of this process's threads).
        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=processes, mp_context=multiprocessing.get_context("spawn")
        )
        submit = pool.submit
    else:
        from dask.distributed import Client

        if own:
            client = Client(client)

        def submit(*a: Any) -> Any:
            return client.submit(*a, retries=2, pure=False)

    futures = {}
    try:
        for scenarios, ids, size in built:
            if not scenarios:
                bar.update(size)
                continue
            fut = submit(_python_chunk, cloudpickle.dumps(scenarios), run_args)
            futures[fut] = (ids, size)
        for fut in _completed(futures, client):
            ids, size = futures[fut]
            try:
                _take(fut.result(), ids, results)
            except Exception as e:  # a lost worker: the chunk's samples fail
                for i in ids:
                    results[i] = _nan_result("failed", f"worker failed: {e!r}")
            bar.update(size)
    except KeyboardInterrupt:
        for fut, (ids, _) in futures.items():
            if not fut.done():
                fut.cancel()
                for i in ids:
                    params.pop(i, None)
        return True
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if own:
            client.close()
    return False


def _completed(futures: Mapping[Any, Any], client: Any) -> Any:
    """The futures as they finish (concurrent.futures or dask)."""
    if client is None:
        import concurrent.futures

        return concurrent.futures.as_completed(list(futures))
    from dask.distributed import as_completed

    return as_completed(list(futures))


def _run_dask(
    sc: Scenario,
    design: _Design,
    chunks: list[range],
    run_args: tuple[float, float, bool, str],
    threads: int | None,
    client: Any,
    params: dict[int, dict[str, Any]],
    results: dict[int, dict[str, Any]],
    bar: Any,
) -> bool:
    from dask.distributed import Client, as_completed

    own = isinstance(client, str)
    if own:
        address = client
        try:
            client = Client(address)
        except ValueError as e:  # a malformed address (an unreachable one is an OSError)
            raise invalid("client", repr(address), f"not a dask scheduler address: {e}") from e
    task_threads = 1 if threads is None else threads
    futures = {}
    pending: dict[Any, tuple[list[int], dict[int, dict[str, Any]], int]] = {}
    interrupted = False
    template = _Template(sc, [a.path for a in design.axes])
    try:
        for idx in chunks:
            configs, ids, p, refused = _build_chunk(sc, design, idx, template)
            params.update(p)
            results.update(refused)
            if not configs:
                bar.update(len(idx))
                continue
            fut = client.submit(_run_chunk, configs, *run_args, task_threads, retries=2, pure=False)
            futures[fut.key] = fut
            pending[fut.key] = (ids, p, len(idx))
        for fut in as_completed(list(futures.values())):
            ids, p, size = pending.pop(fut.key)
            got: dict[int, dict[str, Any]] = {}
            if fut.status == "error":
                exc = fut.exception()
                for i in ids:
                    got[i] = _nan_result("failed", f"dask task failed: {exc!r}")
            else:
                _take(fut.result(), ids, got)
            dup = set(got) & set(results)
            if dup:
                raise RuntimeError(f"samples returned twice: {sorted(dup)[:5]}")
            results.update(got)
            bar.update(size)
    except KeyboardInterrupt:
        interrupted = True
        for ids, _, _ in pending.values():
            for i in ids:
                params.pop(i, None)
        client.cancel(list(futures.values()))
    finally:
        if own:
            client.close()
    return interrupted


def _frame(
    axes: list[Axis],
    params: dict[int, dict[str, Any]],
    results: dict[int, dict[str, Any]],
    keep_trajectory: bool,
) -> Any:
    import pandas as pd

    order = sorted(results)
    cols: dict[str, Any] = {"sample": np.asarray(order, dtype=np.int64)}
    for a in axes:
        vals = [params[i][a.path] for i in order]
        cols[a.path] = vals
    for k in METRICS:
        cols[k] = np.asarray([float(results[i].get(k, math.nan)) for i in order], dtype=float)
    cols["status"] = pd.array([str(results[i].get("status", "failed")) for i in order], dtype=str)
    cols["reason"] = pd.array([str(results[i].get("reason", "")) for i in order], dtype=str)
    cols["t_diverged"] = np.asarray(
        [float(results[i].get("t_diverged", math.nan)) for i in order], dtype=float
    )
    if keep_trajectory:
        for k in _TRAJ:
            cols[k] = [
                np.asarray(results[i][k], dtype=float) if k in results[i] else None for i in order
            ]
    df = pd.DataFrame(cols)
    for a in axes:  # numeric axes as float64 / int64 columns
        if a.kind in ("uniform", "normal", "loguniform"):
            df[a.path] = df[a.path].astype(float)
    return df


def _add_certificate(df: Any, sc: Scenario, params: dict[int, dict[str, Any]]) -> bool:
    """Adds the certificate columns; True when a Ctrl-C stopped the pass (the
    samples not reached keep their rows, uncertified, with the limit
    "not computed: interrupted")."""
    from .stability import certifiable

    ok: list[bool] = []
    limit: list[str] = []
    margin: list[float] = []
    samples = [int(i) for i in df["sample"]]
    interrupted = False
    try:
        for i in samples:
            try:
                c = certifiable(set_paths(sc, params[i]))
                entry = (bool(c.certifiable), str(c.limiting), float(c.margin))
            except Exception as e:  # a sample that cannot be built cannot be certified
                entry = (False, f"invalid: {e}", math.nan)
            ok.append(entry[0])
            limit.append(entry[1])
            margin.append(entry[2])
    except KeyboardInterrupt:
        interrupted = True
        rest = len(samples) - len(ok)
        ok += [False] * rest
        limit += ["not computed: interrupted"] * rest
        margin += [math.nan] * rest
    df["certified"] = np.asarray(ok, dtype=bool)
    df["certify_limit"] = limit
    df["certify_margin"] = np.asarray(margin, dtype=float)
    return interrupted


# ------------------------------------------------------------------ parquet

_META_KEY = b"flexquant.attrs"


def save_parquet(df: pd.DataFrame, path: Any) -> None:
    """Writes a sweep frame to Parquet; ``df.attrs`` go into the file metadata
    as JSON. The file is replaced atomically (:func:`flexquant.files.atomic_write`):
    a failed write leaves the previous results as they were.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's frame.
    path : str or os.PathLike
        The Parquet file to write.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .files import atomic_write

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[_META_KEY] = json.dumps(df.attrs, default=_json_default).encode()
    with atomic_write(path) as fh:
        pq.write_table(table.replace_schema_metadata(meta), fh)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def load_parquet(path: Any) -> pd.DataFrame:
    """Reads a frame written by :func:`save_parquet`, attrs included.

    Parameters
    ----------
    path : str or os.PathLike
        The Parquet file.

    Returns
    -------
    pandas.DataFrame
    """
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    table = pf.read()
    # The file's own key-value metadata: a streamed sweep writes its attrs
    # there when it ends (the schema's copy is the one it started with).
    meta = {**(table.schema.metadata or {}), **(pf.metadata.metadata or {})}
    df = table.to_pandas()
    if "t" in df.columns:
        for k in _TRAJ:
            if k in df.columns:
                df[k] = [None if v is None else np.asarray(v, dtype=float) for v in df[k]]
    df.attrs = json.loads(meta[_META_KEY]) if _META_KEY in meta else {}
    return df


# ------------------------------------------------------------ by extension

#: The file formats of a sweep's frame, by extension (the registry
#: :data:`flexquant.io.FRAMES`).
SWEEP_FORMATS = FRAMES


def save_frame(df: pd.DataFrame, path: Any) -> None:
    """Writes a sweep's frame in the format of the extension of ``path``
    (:data:`SWEEP_FORMATS`: .parquet with :func:`save_parquet`, .csv),
    atomically.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's frame.
    path : str or os.PathLike
        The file to write; its extension is ``.parquet`` or ``.csv``.
    """
    FRAMES.write(df, path)


def load_frame(path: Any) -> pd.DataFrame:
    """Reads a frame written by :func:`save_frame` (a CSV file has no attrs).

    Parameters
    ----------
    path : str or os.PathLike
        A ``.parquet`` or ``.csv`` file; the extension says which.

    Returns
    -------
    pandas.DataFrame
    """
    return cast("pd.DataFrame", FRAMES.read(path))


def write_csv(df: pd.DataFrame, path: Any) -> None:
    """The ``.csv`` writer of :data:`SWEEP_FORMATS`: the rows only.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's frame.
    path : str or os.PathLike
        The file to write.
    """
    from .files import atomic_write

    text = df.to_csv(index=False)
    with atomic_write(path) as fh:
        fh.write(text.encode("utf-8"))


def read_csv(path: Any) -> pd.DataFrame:
    """The ``.csv`` reader of :data:`SWEEP_FORMATS`.

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.

    Returns
    -------
    pandas.DataFrame
    """
    import pandas as pd

    return pd.read_csv(path, keep_default_na=False, na_values=["", "NaN", "nan"])


def keep_rows(df: pd.DataFrame, path: Any) -> Path:
    """Keeps a frame that could not be written to ``path``: as Parquet
    (:func:`load_parquet`; every column and the attrs kept) beside it,
    ``NAME.rows.parquet``, or in the current folder when that fails; never
    in a shared temporary folder, and never through a link
    (:func:`~flexquant.files.atomic_write`).

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's frame.
    path : str or os.PathLike
        The file that could not be written.

    Returns
    -------
    pathlib.Path
        Where the rows are.
    """
    target = Path(path)
    for folder in (target.parent, Path.cwd()):
        keep = folder / f"{target.name}.rows.parquet"
        try:
            save_parquet(df, keep)
            return keep
        except Exception:  # the next place; the caller reports the first error
            continue
    raise OSError(f"could not keep the rows of {str(target)!r} anywhere")


class SweepSummary:
    """What a sweep's frame says about itself (``df.attrs`` and its status
    counts), with a short ``repr`` and a notebook view; from :func:`summary`."""

    def __init__(self, df: pd.DataFrame) -> None:
        self.attrs: dict[str, Any] = dict(df.attrs)
        self.n_rows = len(df)
        self.status = {str(k): int(v) for k, v in df["status"].value_counts().items()}
        ok = df[df["status"] == "ok"]
        self.medians = (
            {k: float(ok[k].median()) for k in METRICS if k in df.columns} if len(ok) else {}
        )
        settling = df["settling_time_s"].to_numpy(dtype=float) if len(df) else np.zeros(0)
        self.not_settled = int(np.sum((df["status"] == "ok").to_numpy() & ~np.isfinite(settling)))

    def _rows(self) -> list[tuple[str, str]]:
        a = self.attrs
        rows = [("samples", f"{self.n_rows} of {a.get('n_samples', self.n_rows)}")]
        if a.get("interrupted"):
            rows.append(("interrupted", "yes: the finished samples only"))
        rows.append(("status", ", ".join(f"{k} {v}" for k, v in self.status.items())))
        rows.append(("ok, not settled", str(self.not_settled)))
        for path, spec in a.get("space", {}).items():
            rows.append((f"axis {path}", _spec_text(spec)))
        for key in ("n", "seed", "method", "settle_band", "steady_window_s"):
            if key in a:
                rows.append((key, str(a[key])))
        sc = a.get("scenario")
        if isinstance(sc, Mapping):
            rows.append(("scenario", str(sc.get("name") or "(unnamed)")))
        for k, v in self.medians.items():
            rows.append((f"median {k}", f"{v:.6g}"))
        return rows

    def __repr__(self) -> str:
        counts = ", ".join(f"{k} {v}" for k, v in self.status.items())
        axes = ", ".join(self.attrs.get("space", {}))
        return f"<SweepSummary {self.n_rows} samples ({counts}) over {axes or 'no axes'}>"

    def _repr_html_(self) -> str:
        from .views import html_table

        return html_table(repr(self), self._rows())


def _spec_text(spec: Any) -> str:
    if isinstance(spec, Mapping):
        if "values" in spec:
            return f"{spec.get('kind')}: {spec['values']}"
        return f"{spec.get('kind')}{tuple(spec.get('params', ()))}"
    return str(spec)


def summary(df: pd.DataFrame) -> SweepSummary:
    """The frame's attributes (space, seed, method, settings, scenario,
    interruption) and status counts as a :class:`SweepSummary`, which prints
    short and shows as a table in a notebook. (``df.attrs`` itself stays a
    plain dict: pandas copies it as one.)

    Parameters
    ----------
    df : pandas.DataFrame
        A frame returned by :func:`~flexquant.sweep` or read by :func:`load_frame`.

    Returns
    -------
    SweepSummary
    """
    return SweepSummary(df)
