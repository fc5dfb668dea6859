"""The writers of a result's files, by extension, as :data:`flexquant.io.RESULTS`
lists them:

=========  =================================================================
``.npz``   every recorded signal, ``z``, the run's counts and the scenario
           as TOML text (``numpy.load``)
``.nc``    netCDF (version 3, written through xarray's scipy engine): the
           Dataset of :meth:`SimResult.to_xarray`, every signal with its unit
``.csv``   the time series only (:meth:`SimResult.to_pandas`), one row per
           recorded instant
``.parquet``  the same time series, the scenario's TOML text and the units
           in the file's metadata
=========  =================================================================

Every file is written with :func:`flexquant.files.atomic_write`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .files import atomic_write
from .simulate import SimResult


def write_npz(result: SimResult, path: Path) -> None:
    """The ``.npz`` writer of :data:`flexquant.io.RESULTS`."""
    arrays: dict[str, Any] = {
        s.name: np.asarray(result.series(s.name)) for s in result.all_signals()
    }
    arrays["z"] = np.asarray(result.z)
    for k, v in result.run_attrs().items():
        arrays[k] = np.asarray(v)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, **arrays)


def write_netcdf(result: SimResult, path: Path) -> None:
    """The ``.nc`` writer of :data:`flexquant.io.RESULTS`."""
    blob = result.to_xarray().to_netcdf(engine="scipy")
    with atomic_write(path) as fh:
        fh.write(bytes(blob))


def write_csv(result: SimResult, path: Path) -> None:
    """The ``.csv`` writer of :data:`flexquant.io.RESULTS`."""
    text = result.to_pandas().to_csv()
    with atomic_write(path) as fh:
        fh.write(text.encode("utf-8"))


def write_parquet(result: SimResult, path: Path) -> None:
    """The ``.parquet`` writer of :data:`flexquant.io.RESULTS`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(result.to_pandas(), preserve_index=True)
    meta = dict(table.schema.metadata or {})
    attrs = result.run_attrs()
    attrs["units"] = result.units
    meta[b"flexquant.result"] = json.dumps(attrs).encode()
    with atomic_write(path) as fh:
        pq.write_table(table.replace_schema_metadata(meta), fh)
