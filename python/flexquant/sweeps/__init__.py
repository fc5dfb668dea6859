"""Monte Carlo and grid sweeps of a scenario's parameters.

:func:`sweep` runs one scenario many times with parameters at dotted paths
(``"controller.kp"``, ``"dead_zone.l1"``, ``"plant.EI"``, ``"controller.mu.3"``,
...) drawn from distributions or taken from grid axes, and returns one
DataFrame row per sample with the Table I metrics and a status. The package
is in four parts:

* :mod:`~flexquant.sweeps.space`: the axes and the design (seeding, order);
* :mod:`~flexquant.sweeps.spec`: :class:`SweepSpec`, a sweep validated in
  one place for this function and for a sweep file;
* :mod:`~flexquant.sweeps.execute`: the chunks as tasks, and the one runner
  over a :class:`concurrent.futures.Executor` (this process, worker
  processes, a dask cluster, or one's own);
* :mod:`~flexquant.sweeps.sinks`: where the rows go (the frame, a Parquet
  stream, the progress bar), and :mod:`~flexquant.sweeps.frames`, the frame
  in files.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from ..config import Scenario
from ..metrics import SETTLE_BAND, STEADY_WINDOW_S
from ..metrics import TABLE1_KEYS as METRICS
from .execute import noise_seed
from .frames import (
    SweepSummary,
    keep_rows,
    load_frame,
    load_parquet,
    read_csv,
    save_frame,
    save_parquet,
    summary,
    write_csv,
)
from .sinks import STATUSES, STREAM_ROWS, StreamError
from .space import DISTRIBUTIONS, MAX_SAMPLES, Axis, parse_space
from .spec import ENGINES, SweepSpec

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DISTRIBUTIONS",
    "ENGINES",
    "MAX_SAMPLES",
    "METRICS",
    "STATUSES",
    "STREAM_ROWS",
    "Axis",
    "StreamError",
    "SweepSpec",
    "SweepSummary",
    "keep_rows",
    "load_frame",
    "load_parquet",
    "noise_seed",
    "parse_space",
    "read_csv",
    "save_frame",
    "save_parquet",
    "summary",
    "sweep",
    "write_csv",
]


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
    executor: cf.Executor | None = None,
) -> pd.DataFrame:
    """Runs ``scenario`` over a parameter space; returns a pandas DataFrame.
    Its parameters are those of :class:`SweepSpec` and of
    :meth:`SweepSpec.run` (their sections follow)."""
    spec = SweepSpec(
        scenario=scenario,
        space=space,
        n=n,
        seed=seed,
        method=method,
        engine=engine,
        chunk_size=chunk_size,
        threads=threads,
        keep_trajectory=keep_trajectory,
        certify=certify,
        settle_band=settle_band,
        steady_window_s=steady_window_s,
    )
    return spec._run(client, processes, executor, progress, out, stacklevel=3)


def _section(doc: str | None, name: str) -> str:
    """The body of the numpydoc section ``name`` of a docstring, dedented."""
    import inspect

    text = inspect.cleandoc(doc or "")
    head = f"{name}\n{'-' * len(name)}\n"
    start = text.index(head) + len(head)
    rest = text[start:]
    ends = [rest.find(f"\n\n{h}\n{'-' * len(h)}") for h in ("Parameters", "Returns", "Notes")]
    end = min((e for e in ends if e >= 0), default=len(rest))
    return rest[:end].rstrip()


def _composed() -> str:
    """The docstring of :func:`sweep`: its summary, then the parameters of
    the spec and of the run and the run's result, each written once, where
    it is checked."""
    import inspect

    summary = inspect.cleandoc(sweep.__doc__ or "")
    params = "\n".join(
        _section(d, "Parameters") for d in (SweepSpec.__doc__, SweepSpec.run.__doc__)
    )
    returns = _section(SweepSpec.run.__doc__, "Returns")
    return f"{summary}\n\nParameters\n----------\n{params}\n\nReturns\n-------\n{returns}"


sweep.__doc__ = _composed()
