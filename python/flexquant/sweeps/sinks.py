"""Where a sweep's rows go as they finish: each sink takes the rows of a
finished chunk (:meth:`add`) and is closed when the sweep ends. A sweep has
one sink for its rows, :class:`Frame` (held in memory, the frame built at the
end) or :class:`Stream` (written to Parquet a row group at a time), and a
:class:`Progress` bar beside it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import Scenario
from ..files import why
from ..metrics import TABLE1_KEYS as METRICS
from ..schema import set_paths
from .frames import META_KEY, json_default, keep_rows, load_parquet
from .space import Axis

if TYPE_CHECKING:
    import pandas as pd

#: Result statuses.
STATUSES = ("ok", "diverged", "invalid", "failed", "cancelled")

Params = dict[int, dict[str, Any]]
Rows = dict[int, dict[str, Any]]


class Progress:
    """A tqdm bar over the samples, moved by the rows each chunk finishes."""

    def __init__(self, total: int, enabled: bool) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=total, desc="sweep", unit="run", disable=not enabled)

    def add(self, params: Params, results: Rows) -> None:
        self.bar.update(len(results))

    def close(self) -> None:
        self.bar.close()


class Frame:
    """Holds the rows in memory; :meth:`frame` builds the sweep's frame, in
    sample order, with the certificate's columns when asked for."""

    def __init__(
        self,
        axes: list[Axis],
        trajectory: tuple[str, ...],
        certify: Scenario | None,
        metrics: tuple[str, ...] = METRICS,
    ) -> None:
        self.axes, self.trajectory, self.certify = axes, trajectory, certify
        self.metrics = metrics
        self.params: Params = {}
        self.results: Rows = {}

    @property
    def count(self) -> int:
        """The rows taken."""
        return len(self.results)

    def add(self, params: Params, results: Rows) -> None:
        twice = results.keys() & self.results.keys()
        if twice:
            raise RuntimeError(f"samples returned twice: {sorted(twice)[:5]}")
        self.params.update(params)
        self.results.update(results)

    def frame(self) -> tuple[pd.DataFrame, bool]:
        """The frame, and whether a Ctrl-C stopped its certificates."""
        df = frame_of(self.axes, self.params, self.results, self.trajectory, self.metrics)
        stopped = self.certify is not None and add_certificate(df, self.certify, self.params)
        return df, stopped


def frame_of(
    axes: list[Axis],
    params: dict[int, dict[str, Any]],
    results: dict[int, dict[str, Any]],
    trajectory: tuple[str, ...],
    metrics: tuple[str, ...] = METRICS,
) -> Any:
    import pandas as pd

    order = sorted(results)
    cols: dict[str, Any] = {"sample": np.asarray(order, dtype=np.int64)}
    for a in axes:
        vals = [params[i][a.path] for i in order]
        cols[a.path] = vals
    for k in metrics:
        cols[k] = np.asarray([float(results[i].get(k, math.nan)) for i in order], dtype=float)
    cols["status"] = pd.array([str(results[i].get("status", "failed")) for i in order], dtype=str)
    cols["reason"] = pd.array([str(results[i].get("reason", "")) for i in order], dtype=str)
    cols["t_diverged"] = np.asarray(
        [float(results[i].get("t_diverged", math.nan)) for i in order], dtype=float
    )
    for k in trajectory:
        cols[k] = [
            np.asarray(results[i][k], dtype=float) if k in results[i] else None for i in order
        ]
    df = pd.DataFrame(cols)
    for a in axes:  # numeric axes as float64 / int64 columns
        if a.kind in ("uniform", "normal", "loguniform"):
            df[a.path] = df[a.path].astype(float)
    return df


def add_certificate(df: Any, sc: Scenario, params: dict[int, dict[str, Any]]) -> bool:
    """Adds the certificate columns; True when a Ctrl-C stopped the pass (the
    samples not reached keep their rows, uncertified, with the limit
    "not computed: interrupted")."""
    from ..stability import certifiable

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


#: Rows per row group of a streamed sweep (``sweep(out=...)``): about 1-2 MB
#: of rows without trajectories.
STREAM_ROWS = 16384


class StreamError(OSError):
    """A streamed sweep's rows could not all be written to its file; the
    message says where each part of them is."""


class Stream:
    """Writes a sweep's rows to Parquet as they finish: the rows added wait
    until :data:`STREAM_ROWS` of them make a row group, so memory holds at
    most one group's rows. After a failed write it writes no more: the rows
    stay in memory, the runs go on, and :meth:`rest` gives what the file
    does not hold."""

    def __init__(
        self,
        path: Any,
        axes: list[Axis],
        trajectory: tuple[str, ...],
        certify: Scenario | None,
        attrs: dict[str, Any],
        metrics: tuple[str, ...] = METRICS,
    ) -> None:
        from ..files import AtomicFile

        self.path = path
        self.axes = axes
        self.metrics = metrics
        self.trajectory, self.certify, self.attrs = trajectory, certify, attrs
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
        self.written: pd.DataFrame | None = None
        self.file = AtomicFile(path)
        self.fh: Any = self.file.fh

    def add(self, params: Params, results: Rows) -> None:
        p, r = self.pending
        p.update(params)
        r.update(results)
        if self.failed is None and len(r) >= STREAM_ROWS:
            self._write()

    def close(self, interrupted: bool, error: str | None = None) -> bool:
        """Writes the rows still waiting and the metadata, and gives the file
        its name; returns whether the sweep counts as interrupted."""
        if self.fh is None:
            return self.interrupted
        if self.failed is None:
            try:
                self._write()
            except KeyboardInterrupt:
                interrupted = True
        self.interrupted = self.interrupted or interrupted or self.failed is not None
        self.attrs["interrupted"] = self.interrupted
        if error is not None:
            self.attrs["error"] = error
        try:
            if self.writer is None:  # no row at all: an empty file with the columns
                self._open(self._table(frame_of(self.axes, {}, {}, self.trajectory, self.metrics)))
            meta = json.dumps(self.attrs, default=json_default).encode()
            self.writer.add_key_value_metadata({META_KEY: meta})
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
                self.written = load_parquet(self.file.tmp)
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
        p, r = self.pending
        df = frame_of(self.axes, p, r, self.trajectory, self.metrics)
        if self.certify is not None:
            add_certificate(df, self.certify, p)
        df.attrs.update(self.attrs)
        return df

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
        df = frame_of(self.axes, p, r, self.trajectory, self.metrics)
        stopped = self.certify is not None and add_certificate(df, self.certify, p)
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


def stream_failed(stream: Stream, out: Any) -> StreamError:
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
