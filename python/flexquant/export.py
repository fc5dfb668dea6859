"""A result in the forms other tools read: an xarray Dataset, and files by
extension, as :data:`flexquant.io.RESULTS` lists them:

=========  =================================================================
``.npz``   every recorded signal, ``z``, the run's counts and the scenario
           as TOML text (``numpy.load``)
``.nc``    netCDF (version 3, written through xarray's scipy engine): the
           Dataset of :func:`to_xarray`, every signal with its unit
``.csv``   the time series only (:meth:`SimResult.to_pandas`), one row per
           recorded instant
``.parquet``  the same time series, the scenario's TOML text and the units
           in the file's metadata
=========  =================================================================

Every file is written with :func:`flexquant.files.atomic_write`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import invalid
from .files import atomic_write
from .io import RESULTS

if TYPE_CHECKING:
    import xarray

    from .simulate import SimResult

#: The file formats of a result, by extension (the registry
#: :data:`flexquant.io.RESULTS`).
RESULT_FORMATS = RESULTS

#: Key of the scenario's TOML text in a file's metadata (netCDF attrs, Parquet
#: schema metadata, an entry of the .npz).
SCENARIO_KEY = "scenario_toml"


def result_format(path: str | os.PathLike[str], name: str = "path") -> str:
    """The extension of ``path`` if it names a result format
    (:data:`RESULT_FORMATS`); otherwise an
    :class:`~flexquant.errors.InvalidParameterError` naming ``name`` and the
    formats. Checked before a run, so that a run is never lost to a name."""
    return RESULTS.check(path, name).ext


def _import_xarray(what: str = "to_xarray") -> Any:
    try:
        import xarray
    except ImportError:
        raise invalid(
            what, "(xarray not installed)", "needs xarray: pip install 'flexquant[xarray]'"
        ) from None
    return xarray


def scenario_text(result: SimResult) -> str | None:
    """The scenario of a result as TOML text; None for one that cannot be
    written (a Python controller, nodal values given as functions)."""
    from .errors import InvalidParameterError

    try:
        return result.scenario.to_toml()
    except InvalidParameterError:
        return None


def _run_attrs(result: SimResult) -> dict[str, Any]:
    from . import __version__

    attrs: dict[str, Any] = {
        "title": result.scenario.name or "flexquant run",
        "source": f"flexquant {__version__}",
        "n_steps": int(result.n_steps),
        "n_updates": int(result.n_updates),
        "n_switches": int(result.n_switches),
        "ts": float(result.ts),
        # netCDF has no booleans
        "success": int(bool(result.success)),
        "message": str(result.message),
    }
    text = scenario_text(result)
    if text is not None:
        attrs[SCENARIO_KEY] = text
    return attrs


def to_xarray(result: SimResult) -> xarray.Dataset:
    """The result as an ``xarray.Dataset``: coordinates ``t`` [s] and ``z``
    [m]; the time series on (t), the deflection profile ``alpha`` on (t, z)
    (absent when the run stored none), each vector signal's components as
    their own variables, the energy works when recorded. Every variable has
    ``units`` and ``long_name`` attributes (from the core's signal table);
    the Dataset's attributes hold the run's counts, ``success``/``message``
    and the scenario as TOML text (``scenario_toml``, absent for a scenario
    that cannot be written). Needs xarray (``pip install 'flexquant[xarray]'``)."""
    from .simulate import SIGNALS

    xr = _import_xarray()
    data: dict[str, Any] = {}
    for s in SIGNALS:
        values = np.asarray(getattr(result, s.name))
        meta = {"units": s.unit, "long_name": s.doc}
        if s.name == "t":
            continue
        if s.shape == "scalar":
            data[s.name] = (("t",), values, meta)
        elif s.shape == "vector":
            for k, c in enumerate(s.components):
                data[c] = (("t",), values[:, k], {**meta, "long_name": f"{c}: {s.doc}"})
        elif s.shape == "profile":
            if values.size:
                data[s.name] = (("t", "z"), values, meta)
        elif values.size:  # energy works, recorded with energy_balance=True
            data[s.name] = (("t",), values, meta)
    coords = {
        "t": ("t", np.asarray(result.t), {"units": "s", "long_name": "time"}),
        "z": ("z", np.asarray(result.z), {"units": "m", "long_name": "node coordinate"}),
    }
    ds: xarray.Dataset = xr.Dataset(data, coords=coords, attrs=_run_attrs(result))
    return ds


def save_result(result: SimResult, path: str | os.PathLike[str]) -> Path:
    """Writes ``result`` to ``path`` in the format of its extension
    (:data:`RESULT_FORMATS`), atomically; returns the path written."""
    return RESULTS.write(result, path)


def write_npz(result: SimResult, path: Path) -> None:
    """The ``.npz`` writer of :data:`RESULT_FORMATS`."""
    arrays: dict[str, Any] = {
        s: np.asarray(getattr(result, s)) for s in _signal_names() if s != "estimates"
    }
    arrays["estimates"] = np.asarray(result.estimates)
    arrays["z"] = np.asarray(result.z)
    for k, v in _run_attrs(result).items():
        arrays[k] = np.asarray(v)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, **arrays)


def write_netcdf(result: SimResult, path: Path) -> None:
    """The ``.nc`` writer of :data:`RESULT_FORMATS`."""
    blob = to_xarray(result).to_netcdf(engine="scipy")
    with atomic_write(path) as fh:
        fh.write(bytes(blob))


def write_csv(result: SimResult, path: Path) -> None:
    """The ``.csv`` writer of :data:`RESULT_FORMATS`."""
    text = result.to_pandas().to_csv()
    with atomic_write(path) as fh:
        fh.write(text.encode("utf-8"))


def write_parquet(result: SimResult, path: Path) -> None:
    """The ``.parquet`` writer of :data:`RESULT_FORMATS`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(result.to_pandas(), preserve_index=True)
    meta = dict(table.schema.metadata or {})
    attrs = _run_attrs(result)
    attrs["units"] = result.units
    meta[b"flexquant.result"] = json.dumps(attrs).encode()
    with atomic_write(path) as fh:
        pq.write_table(table.replace_schema_metadata(meta), fh)


def _signal_names() -> list[str]:
    from .simulate import SIGNALS

    return [s.name for s in SIGNALS]
