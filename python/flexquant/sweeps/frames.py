"""A sweep's frame in files (Parquet with its attrs, CSV; the registry is
:data:`flexquant.io.FRAMES`), and its summary."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..io import FRAMES
from ..metrics import TABLE1_KEYS as METRICS
from .execute import ARM_METRICS, ARM_TRAJECTORY, TRAJECTORY

if TYPE_CHECKING:
    import pandas as pd

#: Every array column a kept trajectory can have, of either model.
ARRAYS: tuple[str, ...] = tuple(dict.fromkeys(TRAJECTORY + ARM_TRAJECTORY))

META_KEY = b"flexquant.attrs"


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

    from ..files import atomic_write

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[META_KEY] = json.dumps(df.attrs, default=json_default).encode()
    with atomic_write(path) as fh:
        pq.write_table(table.replace_schema_metadata(meta), fh)


def json_default(o: Any) -> Any:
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
        for k in ARRAYS:
            if k in df.columns:
                df[k] = [None if v is None else np.asarray(v, dtype=float) for v in df[k]]
    df.attrs = json.loads(meta[META_KEY]) if META_KEY in meta else {}
    return df


def save_frame(df: pd.DataFrame, path: Any) -> None:
    """Writes a sweep's frame in the format of the extension of ``path``
    (:data:`flexquant.io.FRAMES`: .parquet with :func:`save_parquet`, .csv),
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
    """The ``.csv`` writer of :data:`flexquant.io.FRAMES`: the rows only.

    Parameters
    ----------
    df : pandas.DataFrame
        The sweep's frame.
    path : str or os.PathLike
        The file to write.
    """
    from ..errors import invalid
    from ..files import atomic_write

    arrays = [k for k in ARRAYS if k in df.columns]
    if arrays:
        raise invalid(
            "path",
            repr(str(path)),
            f"a CSV cell holds one value, and the frame has the kept trajectories' array "
            f"columns ({', '.join(arrays)}): write it to .parquet",
        )
    text = df.to_csv(index=False)
    with atomic_write(path) as fh:
        fh.write(text.encode("utf-8"))


def read_csv(path: Any) -> pd.DataFrame:
    """The ``.csv`` reader of :data:`flexquant.io.FRAMES`.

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
    counts), with a short ``repr`` and a notebook view; from :func:`summary`.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's frame.
    """

    def __init__(self, df: pd.DataFrame) -> None:
        self.attrs: dict[str, Any] = dict(df.attrs)
        self.n_rows = len(df)
        self.status = {str(k): int(v) for k, v in df["status"].value_counts().items()}
        ok = df[df["status"] == "ok"]
        self.medians = (
            {k: float(ok[k].median()) for k in METRICS + ARM_METRICS if k in df.columns}
            if len(ok)
            else {}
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
        from ..views import html_table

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
