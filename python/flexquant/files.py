"""Reading and writing flexquant's files.

:func:`atomic_write` is the one way flexquant writes a file (scenario TOML,
trajectories, sweep results, tables, figures): the bytes go to a temporary
file in the target's folder, are flushed to disk (fsync) and the temporary
file is then renamed onto the target. A reader sees the previous file or the
new one, never a part of one; a write that fails (disk full, file size
limit, an exception while the content is produced) leaves the previous file
as it was. :func:`read_toml` reads a configuration file, refusing what is not
a non-empty UTF-8 TOML document.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from .errors import ConfigFileError

__all__ = ["atomic_write", "read_toml"]


def why(e: BaseException) -> str:
    """The reason an operation failed, as an error line says it: an OS
    error's own text in lower case ("no space left on device"), otherwise the
    exception's message."""
    if isinstance(e, OSError) and e.strerror:
        return e.strerror.lower()
    return str(e)


def _new_file_mode(target: Path) -> int:
    """The mode the target keeps (an existing file's) or gets (a new file's, by the umask)."""
    try:
        return os.stat(target).st_mode & 0o7777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str]) -> Iterator[IO[bytes]]:
    """A binary file object whose content replaces ``path`` when the block
    ends without an exception, atomically (temporary file in the same folder,
    fsync, rename). On an exception the temporary file is removed and
    ``path`` is left as it was. An existing directory at ``path`` raises
    ``IsADirectoryError`` before anything is written."""
    # A symbolic link is written through: its target file is replaced.
    target = Path(os.path.realpath(path)) if os.path.islink(path) else Path(path)
    if target.is_dir():
        raise IsADirectoryError(21, "Is a directory", str(target))
    folder = target.parent
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    # The rename is durable once the folder's entry is on disk (best effort:
    # not every file system lets a folder be opened and synced).
    with contextlib.suppress(OSError):
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def read_toml(path: str | os.PathLike[str], what: str = "configuration") -> dict[str, Any]:
    """The table of a TOML file. A file that is not UTF-8 text (binary,
    UTF-16), not valid TOML (syntax, a duplicate key) or holds no setting at
    all raises :class:`~flexquant.errors.ConfigFileError` naming the file;
    a file that cannot be opened raises ``OSError`` as ``open`` does."""
    import tomllib

    p = Path(path)
    data = p.read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigFileError(
            f"{what} file {str(p)!r} is not UTF-8 text (byte {e.start}: {data[e.start]:#04x}); "
            "TOML files are UTF-8",
            path=str(p),
            reason="not UTF-8",
        ) from None
    if "\x00" in text:
        raise ConfigFileError(
            f"{what} file {str(p)!r} is not a text file (it holds NUL bytes)",
            path=str(p),
            reason="binary",
        )
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigFileError(
            f"{what} file {str(p)!r} is not valid TOML: {e}", path=str(p), reason=str(e)
        ) from None
    if not table:
        raise ConfigFileError(
            f"{what} file {str(p)!r} is empty (no settings)",
            path=str(p),
            reason="empty",
        )
    return table


def figure_format(path: str | os.PathLike[str], name: str = "path") -> str:
    """The image format a figure at ``path`` is written in, from its suffix;
    a suffix matplotlib cannot write raises
    :class:`~flexquant.errors.InvalidParameterError` listing those it can."""
    from matplotlib.backend_bases import FigureCanvasBase

    from .errors import invalid

    known = sorted(FigureCanvasBase.get_supported_filetypes())
    fmt = Path(path).suffix.lower().lstrip(".")
    if fmt not in known:
        raise invalid(
            name, repr(str(path)), f"the suffix names the image format: one of {', '.join(known)}"
        )
    return fmt


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 100) -> None:
    """Writes a matplotlib figure to ``path`` with :func:`atomic_write`, in
    the format of its suffix (:func:`figure_format`)."""
    fmt = figure_format(path)
    with atomic_write(path) as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)
