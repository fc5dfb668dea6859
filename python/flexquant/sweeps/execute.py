"""How a sweep runs: its samples in chunks, each chunk one task on a
:class:`concurrent.futures.Executor`, which is this process
(:class:`InlineExecutor`), a pool of worker processes, a dask cluster
(``Client.get_executor()``) or any executor a user brings. One runner
(:func:`run`) serves them all: it submits the chunks, hands each finished
chunk's rows to the sweep's sink, answers a Ctrl-C (the rows that finished
are kept, the chunks still out are cancelled) and reports a task that failed
on a worker as its samples' status.

A chunk of a core law is a list of config dicts for the Rust batch
(``_core.simulate_batch``, the GIL released, parallel over ``threads``); a
chunk of a :class:`~flexquant.PythonController` is a list of scenarios run
one after another as :func:`flexquant.simulate` runs them (shipped to other
processes with cloudpickle).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .. import _core
from ..config import PythonController, Scenario
from ..errors import InvalidParameterError, invalid
from ..metrics import TABLE1_KEYS as METRICS
from ..schema import set_paths
from ..twolink import TwoLinkScenario
from .space import Design

#: The metric columns of a sweep of the two-link arm: each joint's Table I
#: metrics, ``{metric}_{joint}`` (the core's ``twolink::batch::metric_names``).
ARM_METRICS: tuple[str, ...] = tuple(_core.two_link_metrics())


#: The array columns of a kept trajectory of the single link.
TRAJECTORY: tuple[str, ...] = ("t", "theta", "tip")
#: The array columns of a kept trajectory of the two-link arm (the core's
#: ``twolink::batch::TRAJECTORY``).
ARM_TRAJECTORY: tuple[str, ...] = tuple(_core.two_link_trajectory())


def metrics_of(scenario: Any) -> tuple[str, ...]:
    """The metric columns of a sweep of ``scenario``: the Table I metrics
    of the single link, or of each joint of the two-link arm."""
    return ARM_METRICS if isinstance(scenario, TwoLinkScenario) else METRICS


def python_laws(scenario: Any) -> list[tuple[str, PythonController]]:
    """The laws written in Python a sweep of ``scenario`` runs, with their
    paths: the single link's ``controller``, or each joint's
    ``joints.J.controller`` of the arm."""
    if isinstance(scenario, TwoLinkScenario):
        return [
            (f"joints.{j}.controller", jt.controller)
            for j, jt in enumerate(scenario.joints, start=1)
            if isinstance(jt.controller, PythonController)
        ]
    ctl = getattr(scenario, "controller", None)
    return [("controller", ctl)] if isinstance(ctl, PythonController) else []


def trajectory_of(scenario: Any) -> tuple[str, ...]:
    """The array columns a sweep of ``scenario`` keeps with
    ``keep_trajectory``: the single link's, or the arm's."""
    return ARM_TRAJECTORY if isinstance(scenario, TwoLinkScenario) else TRAJECTORY


class Settings(NamedTuple):
    """What every sample of a sweep runs with (the metrics' settings, the
    trajectory kept or not, the engine)."""

    settle_band: float
    steady_window_s: float
    keep_trajectory: bool
    engine: str


#: One sample's result: the metrics, "status", "reason", "t_diverged" (and
#: the trajectory's arrays when kept).
Row = dict[str, Any]


class InlineExecutor(cf.Executor):
    """Runs each task in this thread as it is submitted; what the task
    raises, a Ctrl-C included, is its future's exception. The runner keeps
    one task of it out at a time, so a sweep in this process runs its
    chunks one after another (each chunk parallel in the core)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as e:  # the caller's, through result()
            fut.set_exception(e)
        return fut


@dataclass
class Chunk:
    """Consecutive samples of a sweep, built for one task."""

    #: Every sample's parameter values, by sample index.
    params: dict[int, dict[str, Any]]
    #: The results of the samples that could not be built (status "invalid").
    refused: dict[int, Row]
    #: The samples the task runs, in the order of its results.
    ids: list[int]
    #: The task (a function and its arguments), None when no sample runs.
    task: tuple[Callable[..., list[Row]], tuple[Any, ...]] | None


class Tasks:
    """Builds a sweep's chunks into tasks: config dicts for the core's batch
    (from the base's dict where :class:`Template` applies), or scenarios for
    a Python law (pickled with cloudpickle when ``shipped`` to other
    processes). A sample that cannot be built is a result ("invalid"), not
    an abort. A scenario with sensors gives each sample its own noise seed
    (:func:`noise_seed`) unless ``sensors.seed`` is an axis."""

    def __init__(
        self,
        scenario: Scenario | TwoLinkScenario,
        design: Design,
        settings: Settings,
        threads: int | None,
        shipped: bool,
    ) -> None:
        self.scenario, self.design, self.settings = scenario, design, settings
        self.threads = threads
        self.shipped = shipped
        self.arm = isinstance(scenario, TwoLinkScenario)
        self.metrics = metrics_of(scenario)
        self.python = bool(python_laws(scenario))
        paths = [a.path for a in design.axes]
        self.template = None if self.python else Template(scenario, paths)

    def chunk(self, samples: range) -> Chunk:
        params: dict[int, dict[str, Any]] = {}
        refused: dict[int, Row] = {}
        built: list[Any] = []
        ids: list[int] = []
        for pos, i in enumerate(samples):
            vals = self.design.values(i)
            params[i] = vals
            try:
                item = self._sample(i, vals, check=pos == 0)
            except Exception as e:  # a sample that cannot be built is a result
                refused[i] = nan_result("invalid", str(e), metrics=self.metrics)
                continue
            built.append(item)
            ids.append(i)
        task: tuple[Callable[..., list[Row]], tuple[Any, ...]] | None = None
        st = self.settings
        if built and self.python:
            run_args = (st.settle_band, st.steady_window_s, st.keep_trajectory)
            payload: Any = built
            if self.shipped:
                import cloudpickle

                payload = cloudpickle.dumps(built)
            task = (_python_chunk, (payload, run_args))
        elif built and self.arm:
            task = (
                run_arm_batch,
                (built, st.settle_band, st.steady_window_s, st.keep_trajectory, self.threads),
            )
        elif built:
            task = (
                run_batch,
                (
                    built,
                    st.settle_band,
                    st.steady_window_s,
                    st.keep_trajectory,
                    st.engine,
                    self.threads,
                ),
            )
        return Chunk(params, refused, ids, task)

    def _sample(self, i: int, vals: dict[str, Any], check: bool) -> Any:
        """Sample ``i``'s scenario (a Python law) or config dict; ``check``
        compares the template's dict with the full build's."""
        sc = self.scenario
        own = "sensors.seed" not in vals  # the sample's own noise, unless an axis sets it
        if self.python and isinstance(sc, Scenario):
            out = set_paths(sc, vals)
            if own and out.sensors is not None:
                out = out.set("sensors.seed", noise_seed(self.design.seed, i))
            return out
        if self.python and isinstance(sc, TwoLinkScenario):
            arm = set_paths(sc, vals)
            for j, joint in enumerate(arm.joints, start=1):
                path = f"joints.{j}.sensors.seed"
                if joint.sensors is not None and path not in vals:
                    arm = arm.set(path, noise_seed(self.design.seed, i, j))
            return arm
        t = self.template
        cfg = t.build(vals) if t is not None else None
        if cfg is None or check:
            full = set_paths(sc, vals).to_core()
            if cfg is not None and t is not None and not _same(cfg, full):
                t.base = None  # not the same dict: build every sample in full
            cfg = full
        if own and cfg.get("sensors") is not None:
            cfg["sensors"] = dict(cfg["sensors"], seed=noise_seed(self.design.seed, i))
        if self.arm and any(jt.get("sensors") is not None for jt in cfg["joints"]):
            # Each joint's sensors their own noise (unless an axis sets it).
            joints = []
            for j, jt in enumerate(cfg["joints"], start=1):
                if jt.get("sensors") is not None and f"joints.{j}.sensors.seed" not in vals:
                    seed = noise_seed(self.design.seed, i, j)
                    jt = dict(jt, sensors=dict(jt["sensors"], seed=seed))
                joints.append(jt)
            cfg["joints"] = joints
        return cfg


#: Seconds between the runner's looks at a stalled executor
#: (:func:`run`'s ``stalled``) while it waits for a chunk.
POLL_S = 1.0


class Stalled(Exception):
    """The executor can no longer run tasks (a cluster without workers)."""


def run(
    tasks: Tasks,
    chunks: Iterable[range],
    executor: cf.Executor,
    window: int,
    add: Callable[[dict[int, dict[str, Any]], dict[int, Row]], None],
    stalled: Callable[[], str | None] | None = None,
) -> bool:
    """Runs the chunks on ``executor``, at most ``window`` out at a time, and
    gives each sample's values and result to ``add`` as they finish (the
    samples refused as they are built). Returns whether a Ctrl-C stopped
    it: the rows that finished have been added (of a chunk the core was
    running in this process, its samples that finished), the chunks still
    out are cancelled. A task that fails on another executor (a lost
    worker, a task that could not be sent) makes its samples "failed" with
    the reason; in this process it is raised. While it waits, ``stalled``
    (if given) is asked every :data:`POLL_S` whether the executor can still
    run anything; once it gives a reason, every sample not finished is
    "failed" with it and the runner returns, instead of waiting forever."""
    out: dict[cf.Future[Any], Chunk] = {}
    inline = isinstance(executor, InlineExecutor)

    def hand(chunk: Chunk, rows: dict[int, Row]) -> None:
        """Gives ``rows`` of ``chunk`` to the sink, with their values."""
        add({i: chunk.params[i] for i in rows}, rows)

    def fail(chunk: Chunk, reason: str) -> None:
        hand(chunk, {i: nan_result("failed", reason, metrics=tasks.metrics) for i in chunk.ids})

    def build(samples: range) -> Chunk:
        """The chunk's task; its samples refused as it is built are final."""
        chunk = tasks.chunk(samples)
        if chunk.refused:
            hand(chunk, chunk.refused)
        return chunk

    def finish(fut: cf.Future[Any]) -> None:
        chunk = out.pop(fut)
        got: dict[int, Row] = {}
        try:
            _take(fut.result(), chunk.ids, got)
        except KeyboardInterrupt as exc:
            # the chunk's finished runs (the core marks the rest "cancelled")
            partial = getattr(exc, "partial", None)
            if isinstance(partial, list) and len(partial) == len(chunk.ids):
                _take(partial, chunk.ids, got)
            hand(chunk, {i: r for i, r in got.items() if r.get("status") != "cancelled"})
            raise
        except Exception as e:
            if inline:
                raise
            fail(chunk, f"worker failed: {e!r}")
            return
        hand(chunk, got)

    chunks = iter(chunks)
    try:
        for samples in chunks:
            chunk = build(samples)
            if chunk.task is None:
                continue
            fn, args = chunk.task
            out[executor.submit(fn, *args)] = chunk
            while len(out) >= window:
                _finish_some(out, finish, stalled)
        while out:
            _finish_some(out, finish, stalled)
    except KeyboardInterrupt:
        for fut in out:
            fut.cancel()
        return True
    except Stalled as e:
        reason = str(e)
        for fut, chunk in list(out.items()):
            if fut.done():  # finished while the runner gave up: its rows stand
                finish(fut)
            else:
                fut.cancel()
                del out[fut]
                fail(chunk, reason)
        for samples in chunks:  # the chunks not sent: their rows, not run
            fail(build(samples), f"not run: {reason}")
    return False


def _finish_some(
    out: Mapping[cf.Future[Any], Chunk],
    finish: Callable[[cf.Future[Any]], None],
    stalled: Callable[[], str | None] | None,
) -> None:
    """Waits for one of the futures out, then finishes every one done; raises
    :class:`Stalled` when ``stalled`` says nothing will finish."""
    while True:
        timeout = None if stalled is None else POLL_S
        done, _ = cf.wait(list(out), timeout=timeout, return_when=cf.FIRST_COMPLETED)
        if done:
            for fut in done:
                finish(fut)
            return
        reason = stalled() if stalled is not None else None
        if reason is not None:
            raise Stalled(reason)


def nan_result(
    status: str, reason: str, t_div: float = math.nan, metrics: tuple[str, ...] = METRICS
) -> dict[str, Any]:
    out: dict[str, Any] = {k: math.nan for k in metrics}
    out.update(status=status, reason=reason, t_diverged=t_div)
    return out


def run_batch(
    configs: list[dict[str, Any]],
    settle_band: float,
    steady_window_s: float,
    keep_trajectory: bool,
    engine: str,
    threads: int | None,
) -> list[dict[str, Any]]:
    """Runs one chunk of config dicts in the Rust batch (in this process or in a worker)."""
    return _core.simulate_batch(
        configs,
        settle_band=settle_band,
        steady_window_s=steady_window_s,
        keep_trajectory=keep_trajectory,
        threads=threads,
        engine=engine,
    )


def run_arm_batch(
    configs: list[dict[str, Any]],
    settle_band: float,
    steady_window_s: float,
    keep_trajectory: bool,
    threads: int | None,
) -> list[dict[str, Any]]:
    """Runs one chunk of the two-link arm's config dicts in the Rust batch."""
    return _core.simulate_two_link_batch(
        configs,
        settle_band=settle_band,
        steady_window_s=steady_window_s,
        keep_trajectory=keep_trajectory,
        threads=threads,
    )


def noise_seed(seed: int, i: int, joint: int | None = None) -> int:
    """The sensor-noise seed of sample ``i`` of a sweep seeded ``seed``: a
    sweep of a scenario with sensors gives each sample its own noise
    realisation (unless ``sensors.seed`` is an axis of the space), from
    ``SeedSequence([seed, i, 1])``, a stream apart from the sample's parameter
    draws. ``scenario.set("sensors.seed", noise_seed(seed, i))`` rebuilds
    the sample's run. Of the two-link arm, joint ``j``'s sensors take
    ``SeedSequence([seed, i, 1, j])``:
    ``arm.set(f"joints.{j}.sensors.seed", noise_seed(seed, i, j))``.

    Parameters
    ----------
    seed : int
        The sweep's seed.
    i : int
        The sample's index.
    joint : int, optional
        The arm's joint (1 or 2) whose sensors the seed is for.

    Returns
    -------
    int
    """
    words = [seed, i, 1] if joint is None else [seed, i, 1, joint]
    state = np.random.SeedSequence(words).generate_state(1, np.uint64)
    return int(state[0])


class Template:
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

    def __init__(self, sc: Scenario | TwoLinkScenario, paths: Sequence[str]) -> None:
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


def check_shippable(ctl: Any, path: str = "controller") -> None:
    """A Python law (at ``path``) must survive cloudpickle to run in other
    processes."""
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
            f"{path}.law",
            repr(ctl.law),
            f"cannot be shipped to worker processes with cloudpickle ({type(e).__name__}: {e}); "
            "sweep it with processes=None and no client (in this process)",
        ) from e


def _python_sample(
    sc: Scenario | TwoLinkScenario,
    settle_band: float,
    steady_window_s: float,
    keep_trajectory: bool,
) -> dict[str, Any]:
    """One sample of a Python law (the single link's, or at a joint of the
    arm), with the statuses, reasons and columns of the core's batch."""
    from ..errors import DivergedError
    from ..metrics import step_metrics
    from ..simulate import simulate

    metrics = metrics_of(sc)
    out: dict[str, Any]
    res: Any = None
    try:
        if isinstance(sc, TwoLinkScenario):
            res = sc.replace(store_profile=False).simulate()
        else:
            res = simulate(sc.replace(store_profile=False, energy_balance=False))
    except InvalidParameterError as e:
        return nan_result("invalid", str(e), metrics=metrics)
    except DivergedError as e:
        t = float(getattr(e, "t", math.nan))
        out = nan_result("diverged", f"simulation diverged at t = {t:.6f} s", t, metrics)
        res = getattr(e, "partial", None)
    except Exception as e:  # the law failed: the sample's status, not an abort
        out = nan_result("failed", f"{type(e).__name__}: {e}", metrics=metrics)
        res = getattr(e, "partial", None)
    else:
        out = {"status": "ok", "reason": "", "t_diverged": math.nan}
        # Each joint's metrics on its angle and its link's tip, {key}_{j}.
        runs = (
            [(f"_{j}", f"theta_{j}", f"tip_{j}", jt.theta_d) for j, jt in enumerate(sc.joints, 1)]
            if isinstance(sc, TwoLinkScenario)
            else [("", "theta", "tip", sc.theta_d)]
        )
        for suffix, theta, tip, target in runs:
            m = step_metrics(
                res.t,
                res.series(theta),
                res.series(tip),
                target,
                settle_band=settle_band,
                steady_window_s=steady_window_s,
            )
            out.update({f"{k}{suffix}": v for k, v in m.items()})
    if keep_trajectory:
        empty = np.zeros(0)
        for k in trajectory_of(sc):
            if res is None:
                out[k] = empty
            else:
                out[k] = res.t if k == "t" else res.series(k)
    return out


def _python_chunk(payload: Any, run_args: tuple[float, float, bool]) -> list[dict[str, Any]]:
    """Runs the scenarios of a chunk (a list, or cloudpickle bytes of one)
    one after another; results in the order of the list."""
    if isinstance(payload, bytes):
        import cloudpickle

        payload = cloudpickle.loads(payload)
    out: list[dict[str, Any]] = []
    try:
        for k, sc in enumerate(payload):
            r = _python_sample(sc, *run_args)
            r["index"] = k
            out.append(r)
    except KeyboardInterrupt as exc:
        # The samples that finished, the rest "cancelled", as the core's
        # batch hands them back on a Ctrl-C.
        rest = [
            dict(nan_result("cancelled", "interrupted"), index=k)
            for k in range(len(out), len(payload))
        ]
        exc.partial = out + rest  # type: ignore[attr-defined]
        raise
    return out
