"""The file formats flexquant writes, by extension: one registry per kind of
data (:data:`RESULTS` for a run's result, :data:`FRAMES` for a sweep's
frame, :data:`ANIMATIONS` for a run's animation), which the checks before
a run, the writers and readers and the command line's help all read.

A format names its writer (and reader) as ``"module:function"``, imported
when a file is written, so that the registry, and the command line that
lists it, import neither pandas nor xarray, and so that the modules that
hold the data (:class:`~flexquant.SimResult`) need not import the modules
that write it. A new format is one entry here and its writer in the module
of its kind.

Examples
--------
>>> from flexquant import io
>>> io.RESULTS.check("run.nc").ext
'.nc'
>>> ", ".join(io.FRAMES)
'.parquet, .csv'
"""

from __future__ import annotations

import importlib
import os
import shutil
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from .errors import invalid

__all__ = ["ANIMATIONS", "FRAMES", "RESULTS", "Format", "Formats", "optional"]


@dataclass(frozen=True)
class Format:
    """One file format of a kind of data.

    Parameters
    ----------
    ext : str
        The extension that names it, lower case with its dot (``".npz"``).
    holds : str
        What a file of it holds, for the documentation.
    brief : str
        The same in a few words, for the command line's help.
    writer : str
        ``"module:function"`` writing the data to a path, atomically:
        ``function(data, path)``.
    reader : str or None, optional
        ``"module:function"`` reading a path back, if the format is read.
    needs : str or None, optional
        A module the format needs that flexquant does not require, with the
        extra that installs it (``"xarray"``: ``flexquant[xarray]``).
    program : str or None, optional
        A program the format needs on the ``PATH`` (``"ffmpeg"``).
    """

    ext: str
    holds: str
    brief: str
    writer: str
    reader: str | None = None
    needs: str | None = None
    program: str | None = None

    def available(self, name: str = "path") -> None:
        """Raises an :class:`~flexquant.errors.InvalidParameterError` naming
        ``name`` when the module or the program the format needs is missing.

        Parameters
        ----------
        name : str, optional
            The parameter the path was given as.
        """
        if self.program is not None and shutil.which(self.program) is None:
            raise invalid(
                name,
                f"(a {self.ext} file; {self.program} not found)",
                f"a {self.ext} file needs {self.program} on the PATH",
            )
        if self.needs is not None:
            optional(self.needs, name, f"(a {self.ext} file; {self.needs} not installed)")


def optional(module: str, name: str, value: str | None = None) -> Any:
    """The optional dependency ``module`` (installed by flexquant's extra of
    the same name), imported; where it is missing, an
    :class:`~flexquant.errors.InvalidParameterError` naming ``name`` that
    says what to install.

    Parameters
    ----------
    module : str
        The module, also the name of the extra (``"xarray"``).
    name : str
        The parameter or method that needs it, for the error.
    value : str or None, optional
        The value the error shows; ``"(MODULE not installed)"`` by default.

    Returns
    -------
    module
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise invalid(
            name,
            value or f"({module} not installed)",
            f"needs {module}: pip install 'flexquant[{module}]'",
        ) from None


def _function(spec: str) -> Callable[..., Any]:
    module, _, attr = spec.partition(":")
    return cast("Callable[..., Any]", getattr(importlib.import_module(module), attr))


class Formats(Mapping[str, Format]):
    """The formats of one kind of data, by extension (a read-only mapping).

    Parameters
    ----------
    what : str
        The kind of data, for errors (``"a result"``).
    formats : list of Format
        Its formats, in the order the help lists them.
    """

    def __init__(self, what: str, formats: list[Format]) -> None:
        self.what = what
        self._by_ext = {f.ext: f for f in formats}

    def __getitem__(self, ext: str) -> Format:
        return self._by_ext[ext]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_ext)

    def __len__(self) -> int:
        return len(self._by_ext)

    def __repr__(self) -> str:
        return f"Formats({self.what!r}: {', '.join(self)})"

    def check(self, path: str | os.PathLike[str], name: str = "path") -> Format:
        """The format the extension of ``path`` names, checked before any
        work so that none is lost to a file name.

        Parameters
        ----------
        path : str or os.PathLike
            The file.
        name : str, optional
            The parameter the path was given as, for the error.

        Returns
        -------
        Format

        Raises
        ------
        flexquant.errors.InvalidParameterError
            For an extension not listed, or a format whose module is missing.
        """
        ext = Path(path).suffix.lower()
        if ext not in self._by_ext:
            raise invalid(
                name,
                repr(str(path)),
                f"the extension names the format of {self.what}: one of {', '.join(self)}",
            )
        fmt = self._by_ext[ext]
        fmt.available(name)
        return fmt

    def write(self, data: Any, path: str | os.PathLike[str], **options: Any) -> Path:
        """Writes ``data`` to ``path`` in the format of its extension.

        Parameters
        ----------
        data : object
            What the kind's writers take (a result, a frame).
        path : str or os.PathLike
            The file.
        **options
            Passed on to the writer (an animation's ``fps``, ...).

        Returns
        -------
        pathlib.Path
            The path written.
        """
        _function(self.check(path).writer)(data, Path(path), **options)
        return Path(path)

    def read(self, path: str | os.PathLike[str], name: str = "path") -> Any:
        """Reads a file written in one of the formats that are read back.

        Parameters
        ----------
        path : str or os.PathLike
            The file.
        name : str, optional
            The parameter the path was given as, for the error.

        Returns
        -------
        object
            What the format's reader returns.
        """
        fmt = self.check(path, name)
        if fmt.reader is None:
            raise invalid(name, repr(str(path)), f"{fmt.ext} files of {self.what} are not read")
        return _function(fmt.reader)(Path(path))

    def describe(self) -> str:
        """The formats in a few words each, for help texts.

        Returns
        -------
        str
            ``".npz (...), .nc (...)"``.
        """
        return ", ".join(f"{f.ext} ({f.brief})" for f in self._by_ext.values())


#: The formats of a run's result (:meth:`SimResult.save`,
#: ``flexquant simulate --out``).
RESULTS = Formats(
    "a result",
    [
        Format(
            ".npz",
            "every signal, z, the run's counts and the scenario as TOML text (numpy)",
            "all signals",
            "flexquant.export:write_npz",
        ),
        Format(
            ".nc",
            "every signal with its unit, the counts and the scenario (netCDF 3, "
            "written through xarray's scipy engine)",
            "netCDF, needs xarray",
            "flexquant.export:write_netcdf",
            needs="xarray",
        ),
        Format(
            ".csv",
            "the time series, one row per recorded instant",
            "time series",
            "flexquant.export:write_csv",
        ),
        Format(
            ".parquet",
            "the time series, with the units, counts and scenario in the file's metadata",
            "time series",
            "flexquant.export:write_parquet",
        ),
    ],
)

#: The formats of a sweep's frame (``sweep(out=...)``, ``flexquant sweep
#: --out``, :func:`flexquant.sweeps.save_frame`).
FRAMES = Formats(
    "a sweep's frame",
    [
        Format(
            ".parquet",
            "the rows, and df.attrs (space, seed, scenario, ...) in the metadata",
            "rows and the sweep's settings",
            "flexquant.sweeps.frames:save_parquet",
            "flexquant.sweeps.frames:load_parquet",
        ),
        Format(
            ".csv",
            "the rows only (a frame with kept trajectories is refused: write .parquet)",
            "rows",
            "flexquant.sweeps.frames:write_csv",
            "flexquant.sweeps.frames:read_csv",
        ),
    ],
)

#: The formats of a run's animation (:meth:`SimResult.animate`,
#: ``flexquant simulate --animate``).
ANIMATIONS = Formats(
    "an animation",
    [
        Format(
            ".gif",
            "the frames as palette images (Pillow)",
            "Pillow",
            "flexquant.animation:animate",
        ),
        Format(
            ".mp4",
            "the frames as H.264 video, streamed to ffmpeg",
            "needs ffmpeg",
            "flexquant.animation:animate",
            program="ffmpeg",
        ),
    ],
)
