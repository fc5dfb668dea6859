"""What a sweep is: :class:`SweepSpec`, the scenario, the space and the
settings of one sweep, validated in one place for :func:`flexquant.sweep`,
for a sweep file (``SweepSpec.load``, the command line's ``flexquant sweep
CONFIG.toml``) and for a spec built by hand. Where it runs (this process,
worker processes, a dask cluster, an executor of one's own), whether it
shows a progress bar and where its rows stream to are arguments of
:meth:`SweepSpec.run`, not part of the spec."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import json
import os
import warnings
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _core
from ..config import ProposedController, Scenario
from ..errors import InvalidParameterError, OutOfMemoryError, invalid
from ..files import why
from ..io import FRAMES
from ..metrics import SETTLE_BAND, STEADY_WINDOW_S, check_number
from ..twolink import TwoLinkScenario
from . import execute
from .sinks import Frame, Progress, Stream, StreamError, stream_failed
from .space import DISTRIBUTIONS, Design, parse_space

if TYPE_CHECKING:
    import pandas as pd

#: The batch engines (``engine=``).
ENGINES = ("dense", "modal")
#: Seconds a dask cluster may go without a worker before a sweep on it
#: gives up: the samples not finished are "failed", their reason says so,
#: and the rows that finished are kept (a cluster whose workers all died
#: would otherwise be waited for forever).
WORKERLESS_S = 30.0
#: Chunks a sweep keeps out at a time on an executor other than this
#: process: enough to keep a cluster's workers busy while the chunks not yet
#: sent stay unbuilt (64 chunks of 64 samples hold about 4,000 configs).
WINDOW = 64


def _flag(name: str, value: Any) -> None:
    if not isinstance(value, bool | np.bool_):
        raise invalid(name, repr(value), "must be True or False")


def _positive_int(name: str, value: Any, none: bool = False) -> None:
    if none and value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise invalid(
            name, repr(value), "must be a positive integer" + (" or None" if none else "")
        )


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """One sweep: ``scenario`` run over ``space``, with the settings of
    :func:`flexquant.sweep` (which builds one and runs it). Every value is
    checked when the spec is built; a bad one is an
    :class:`~flexquant.InvalidParameterError` naming it. ``design`` maps a
    sample index to its values.

    A sweep file is the spec as TOML (:meth:`from_dict`, :meth:`load`)::

        scenario = "paper-proposed"   # a preset, a scenario file, or a [scenario] table
        n = 200
        seed = 1
        engine = "modal"
        [overrides]
        t_end = 5.0
        [space]
        "controller.k" = ["uniform", 8.0, 12.0]
        "quantizer.eps" = [0.3, 0.5]

    Parameters
    ----------
    scenario : Scenario
        The base scenario; each sample changes the paths in ``space``.
    space : mapping
        Dotted path -> ``("uniform", lo, hi)``, ``("normal", mean, sd)``,
        ``("loguniform", lo, hi)`` (lo > 0), ``("choice", [values])`` or a list
        (grid axis). Grid axes form a Cartesian product; random axes are drawn
        ``n`` times per grid point. Two axes may not set the same field
        (``"controller.mu.1"`` and ``"controller.mu.01"``), and an axis
        replacing a component or a sequence (``"disturbance"``,
        ``"controller.kind"``) must come before the axes inside it. At most
        :data:`~flexquant.sweeps.MAX_SAMPLES` samples (grid points times
        ``n``) run in one sweep.
    n : int, optional
        Draws per grid point (required with random axes; default 1 otherwise).
    seed : int
        One seed for the sweep (see :mod:`flexquant.sweeps.space`).
    method : "random" or "lhs"
        Independent draws or a Latin hypercube for the random axes.
    chunk_size : int
        Configs per call of the batch runner (per dask task).
    threads : int, optional
        Threads per batch (None: the core's default in-process, 1 per dask task).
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
    """

    scenario: Scenario | TwoLinkScenario
    space: Mapping[str, Any]
    n: int | None = None
    seed: int = 0
    method: str = "random"
    engine: str = "dense"
    chunk_size: int = 64
    threads: int | None = None
    keep_trajectory: bool = False
    certify: bool = False
    settle_band: float = SETTLE_BAND
    steady_window_s: float = STEADY_WINDOW_S
    design: Design = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        sc = self.scenario
        if not isinstance(sc, Scenario | TwoLinkScenario):
            raise TypeError(
                f"scenario must be a flexquant.Scenario or TwoLinkScenario, got {type(sc).__name__}"
            )
        _flag("certify", self.certify)
        if isinstance(sc, TwoLinkScenario):
            for name, value, why_not in (
                ("certify", self.certify, "the certificate (Theorem 1) is the single link's"),
                ("engine", self.engine != "dense", "the modal engine is the single link's"),
            ):
                if value:
                    raise invalid(name, None, f"a sweep of the two-link arm: {why_not}")
        if (
            self.certify
            and isinstance(sc, Scenario)
            and not isinstance(sc.controller, ProposedController)
        ):
            raise invalid(
                "certify",
                None,
                "the certificate (Theorem 1) covers the proposed controller; the scenario's is "
                f"{type(sc.controller).__name__}",
            )
        _positive_int("chunk_size", self.chunk_size)
        _flag("keep_trajectory", self.keep_trajectory)
        check_number("settle_band", self.settle_band)
        check_number("steady_window_s", self.steady_window_s)
        if not isinstance(self.engine, str) or self.engine not in ENGINES:
            raise invalid(
                "engine", repr(self.engine), f"must be one of {', '.join(map(repr, ENGINES))}"
            )
        _positive_int("threads", self.threads, none=True)
        # An empty batch: the core checks the metric settings before anything
        # runs (a cluster would otherwise report them in every sample's status).
        _core.simulate_batch(
            [],
            settle_band=self.settle_band,
            steady_window_s=self.steady_window_s,
            engine=self.engine,
        )

        design = Design(parse_space(self.space, sc), self.n, self.seed, self.method)
        object.__setattr__(self, "design", design)
        if self.keep_trajectory:
            _check_trajectory_memory(sc, design.size)

    # ------------------------------------------------------------ the file

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], base: str | os.PathLike[str] = ".") -> SweepSpec:
        """The spec of a sweep file's table: ``scenario`` (a preset name
        such as ``"paper-proposed"``, a scenario file relative to ``base``, or
        a table; default the paper's proposed preset), ``overrides`` (dotted
        path = value, set on the scenario), ``space`` (a list whose first
        entry is a distribution's name is that distribution, any other list
        a grid axis) and the other fields by name. An unknown key is refused
        naming it and the known ones."""
        if not isinstance(d, Mapping):
            raise invalid("sweep", repr(d), "must be a table")
        known = sorted({f.name for f in dataclasses.fields(cls) if f.init} | {"overrides"})
        unknown = sorted(set(d) - set(known))
        if unknown:
            raise invalid(unknown[0], None, f"unknown sweep config key (known: {', '.join(known)})")
        sc = scenario_from(d.get("scenario", "paper-proposed"), Path(base))
        overrides = d.get("overrides", {})
        if not isinstance(overrides, Mapping):
            raise invalid(
                "overrides",
                repr(overrides),
                "must be a table of dotted path = value, e.g. [overrides] t_end = 2.0",
            )
        if overrides:
            from ..schema import set_paths

            sc = set_paths(sc, dict(overrides))
        raw = d.get("space", {})
        if not isinstance(raw, Mapping):
            raise invalid(
                "space",
                repr(raw),
                'must be a table of dotted path = spec, e.g. [space] "controller.kp" = [10, 20]',
            )
        space = {
            path: tuple(v) if isinstance(v, list) and v and v[0] in DISTRIBUTIONS else v
            for path, v in raw.items()
        }
        rest = {k: v for k, v in d.items() if k not in ("scenario", "overrides", "space")}
        return cls(scenario=sc, space=space, **rest)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SweepSpec:
        """The spec of the sweep file ``path`` (:meth:`from_dict`; a scenario
        file it names is read relative to it)."""
        from ..files import read_toml

        return cls.from_dict(read_toml(Path(path), "sweep config"), Path(path).parent)

    # --------------------------------------------------------------- running

    def attrs(self) -> dict[str, Any]:
        """What the frame's ``attrs`` say of the spec: the space (JSON form),
        n, seed, method, the metric settings, the sample count, the engine,
        and the scenario where it can be written as JSON."""
        d = self.design
        attrs: dict[str, Any] = dict(
            space={a.path: a.to_json() for a in d.axes},
            n=d.n,
            seed=d.seed,
            method=self.method,
            settle_band=float(self.settle_band),
            steady_window_s=float(self.steady_window_s),
            n_samples=d.size,
            engine=self.engine,
        )
        try:
            attrs["scenario"] = json.loads(json.dumps(self.scenario.to_dict()))
        except Exception:  # a scenario with callables or non-JSON values is left out
            pass
        return attrs

    def run(
        self,
        *,
        client: Any = None,
        processes: int | None = None,
        executor: cf.Executor | None = None,
        progress: bool = True,
        out: str | os.PathLike[str] | None = None,
    ) -> pd.DataFrame:
        """Runs the sweep.

        Parameters
        ----------
        client : dask.distributed.Client or str, optional
            Runs the chunks as dask tasks through ``client.get_executor()``
            (retries=2); a string is a scheduler address.
        processes : int, optional
            For a :class:`~flexquant.PythonController`: run the chunks in this
            many worker processes (the law shipped with cloudpickle); None runs
            them one after another in this process. With ``client`` the chunks
            go to dask workers instead. Either way every sample runs as
            :func:`flexquant.simulate` runs it, so the results are those of a
            serial loop, bit for bit. A law that cannot be pickled is refused
            naming ``controller.law``. Core controllers (expression laws among
            them) run in the Rust batch and take ``threads`` instead.
        executor : concurrent.futures.Executor, optional
            Runs the chunks as tasks of this executor (a process pool,
            ``mpi4py.futures.MPIPoolExecutor``, ...): each task is a module-level
            function and its arguments, pickled as the executor does it, at most
            :data:`flexquant.sweeps.spec.WINDOW` chunks out at a time. One of
            ``client``, ``processes`` and ``executor`` at most.
        progress : bool
            A tqdm bar over samples.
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
        """
        return self._run(client, processes, executor, progress, out, stacklevel=3)

    def _run(
        self,
        client: Any,
        processes: int | None,
        executor: cf.Executor | None,
        progress: bool,
        out: str | os.PathLike[str] | None,
        stacklevel: int,
    ) -> pd.DataFrame:
        _flag("progress", progress)
        laws = execute.python_laws(self.scenario)
        python_law = bool(laws)
        _positive_int("processes", processes, none=True)
        if processes is not None and not python_law:
            raise invalid(
                "processes",
                repr(processes),
                "applies to a PythonController; core controllers run in the Rust batch "
                "(use threads)",
            )
        if executor is not None and not isinstance(executor, cf.Executor):
            raise invalid(
                "executor", repr(executor), "must be a concurrent.futures.Executor or None"
            )
        given = [
            k
            for k, v in (("client", client), ("processes", processes), ("executor", executor))
            if v is not None
        ]
        if len(given) > 1:
            raise invalid(
                given[1], None, f"give one of client, processes, executor (also given: {given[0]})"
            )
        if given:
            for path, ctl in laws:
                execute.check_shippable(ctl, path)
        # The frame is built after the runs, also after a Ctrl-C: import pandas
        # now, so that the answer to an interrupt does not wait for its first
        # import (~0.3 s, several times that on a loaded machine).
        import pandas  # noqa: F401

        d = self.design
        attrs = self.attrs()
        cert = self.scenario if self.certify and isinstance(self.scenario, Scenario) else None
        metrics = execute.metrics_of(self.scenario)
        kept = execute.trajectory_of(self.scenario) if self.keep_trajectory else ()
        stream: Stream | None = None
        frame: Frame | None = None
        if out is not None:
            if FRAMES.check(out, "out").ext != ".parquet":
                raise invalid("out", repr(str(out)), "rows are streamed to a .parquet file")
            try:
                stream = Stream(out, d.axes, kept, cert, attrs, metrics)
            except OSError as e:
                raise StreamError(f"cannot write {str(out)!r}: {why(e)}") from e
        else:
            frame = Frame(d.axes, kept, cert, metrics)
        sink: Stream | Frame = stream if stream is not None else frame  # type: ignore[assignment]
        bar = Progress(d.size, progress)

        def add(params: dict[int, dict[str, Any]], rows: dict[int, dict[str, Any]]) -> None:
            sink.add(params, rows)
            bar.add(params, rows)

        size = self.chunk_size
        chunks = (range(s, min(s + size, d.size)) for s in range(0, d.size, size))
        interrupted = False
        try:
            with _executor(self, client, processes, executor) as (ex, window, threads, stalled):
                settings = execute.Settings(
                    self.settle_band, self.steady_window_s, self.keep_trajectory, self.engine
                )
                shipped = not isinstance(ex, execute.InlineExecutor)
                tasks = execute.Tasks(self.scenario, d, settings, threads, shipped)
                interrupted = execute.run(tasks, chunks, ex, window, add, stalled)
        except BaseException as e:
            if stream is not None:  # the rows that finished stay in the file
                stream.close(interrupted=True, error=f"{type(e).__name__}: {e}")
            raise
        finally:
            bar.close()

        if stream is not None:
            interrupted = stream.close(interrupted)
            if stream.failed is not None:
                raise stream_failed(stream, out) from stream.failed
        if not interrupted and sink.count != d.size:
            raise RuntimeError(f"sweep lost {d.size - sink.count} of {d.size} samples")
        if stream is not None:
            read = stream.written if stream.written is not None else stream.rest()
            df = read.sort_values("sample", kind="stable", ignore_index=True)
            df.attrs = read.attrs
        else:
            assert frame is not None
            df, stopped = frame.frame()
            interrupted = interrupted or stopped
            df.attrs.update(attrs, interrupted=interrupted)
        if interrupted:
            warnings.warn(
                f"sweep interrupted: returning {len(df)} of {d.size} samples "
                "(df.attrs['interrupted'] = True)",
                RuntimeWarning,
                stacklevel=stacklevel,
            )
        return df


@contextlib.contextmanager
def _executor(
    spec: SweepSpec, client: Any, processes: int | None, executor: cf.Executor | None
) -> Iterator[tuple[cf.Executor, int, int | None, Callable[[], str | None] | None]]:
    """The executor a sweep runs on, how many chunks it keeps out there, the
    threads of each core batch (on another executor one, unless ``threads``
    says otherwise: its workers are the parallelism), and what says when it
    can no longer run anything (:func:`execute.run`'s ``stalled``)."""
    threads = 1 if spec.threads is None else spec.threads
    if executor is not None:
        yield executor, WINDOW, threads, None
    elif processes is not None:
        import multiprocessing

        # spawn: the workers start clean (no copy of this process's threads).
        pool = cf.ProcessPoolExecutor(
            max_workers=processes, mp_context=multiprocessing.get_context("spawn")
        )
        try:
            yield pool, WINDOW, threads, None
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    elif client is not None:
        from dask.distributed import Client

        own = isinstance(client, str)
        if own:
            address = client
            try:
                client = Client(address)
            except ValueError as e:  # a malformed address (an unreachable one is an OSError)
                raise invalid("client", repr(address), f"not a dask scheduler address: {e}") from e
        try:
            ex = client.get_executor(retries=2, pure=False)
            try:
                yield ex, WINDOW, threads, _workerless(client, WORKERLESS_S)
            finally:
                ex.shutdown(wait=False)
        finally:
            if own:
                client.close()
    else:
        yield execute.InlineExecutor(), 1, spec.threads, None


def _workerless(client: Any, grace: float) -> Callable[[], str | None]:
    """Says when the dask cluster of ``client`` has had no worker for
    ``grace`` seconds (the scheduler's count of workers, without their
    details; a scheduler that cannot be asked counts as none)."""
    import time

    seen = time.monotonic()

    def stalled() -> str | None:
        nonlocal seen
        now = time.monotonic()
        try:
            try:  # the count alone, where the scheduler gives it
                info = client.scheduler_info(n_workers=0)
            except TypeError:  # distributed before 2025: every worker's details
                info = client.scheduler_info()
            workers = int(info.get("n_workers", len(info.get("workers", {}))))
        except Exception:  # the scheduler cannot be asked: no worker either
            workers = 0
        if workers > 0:
            seen = now
            return None
        if now - seen < grace:
            return None
        return f"the dask cluster has had no worker for {grace:g} s"

    return stalled


def scenario_from(value: Any, base: Path) -> Scenario | TwoLinkScenario:
    """The scenario a sweep file names: a preset (``"paper-proposed"``), a
    scenario file (relative to ``base``), or a table."""
    from ..errors import ConfigFileError
    from ..scenarios import from_table, load, named, names

    if isinstance(value, Mapping):
        if not value:
            raise invalid(
                "scenario", "{}", "an empty [scenario] table; name a preset or a file, or fill it"
            )
        return from_table(value)
    if not isinstance(value, str):
        raise invalid("scenario", None, "a preset name, a TOML path or a [scenario] table")
    preset = named(value)
    if preset is not None:
        return preset
    path = Path(value)
    if not path.is_absolute():
        path = base / path
    if not path.exists():
        raise invalid(
            "scenario", repr(value), f"not a preset ({names()}) nor an existing TOML file"
        )
    try:
        return load(path)
    except (OSError, ConfigFileError, InvalidParameterError) as e:
        reason = why(e) if isinstance(e, OSError) else str(e)
        raise invalid(
            "scenario", repr(value), f"{str(path)!r} is not a valid scenario file: {reason}"
        ) from e


#: Bytes a kept trajectory's column takes per recorded instant: a float64,
#: held by the core's result and again by the frame's arrays.
TRAJECTORY_BYTES_PER_VALUE = 2 * 8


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


def _check_trajectory_memory(scenario: Scenario | TwoLinkScenario, samples: int) -> None:
    """Refuses up front a sweep whose kept trajectories cannot fit in memory
    (estimated from the base scenario's recorded instants), instead of
    running until an allocation aborts the process and every row is lost."""
    if isinstance(scenario, Scenario):
        # As a sweep runs each sample: without the profile and the works.
        instants = _core.recorded_instants(
            scenario.replace(store_profile=False, energy_balance=False).to_core()
        )
    else:  # every stride-th step, the first and the last
        instants = round(scenario.t_end / scenario.dt) // scenario.stride + 2
    columns = len(execute.trajectory_of(scenario))
    need = samples * instants * columns * TRAJECTORY_BYTES_PER_VALUE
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
