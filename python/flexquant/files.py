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
import errno
import os
import sys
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


def writable_target(path: str | os.PathLike[str]) -> Path:
    """``path`` if it may be written: a new name or a regular file. An
    existing directory raises ``IsADirectoryError``; a symbolic link, a
    device, a pipe or a socket ``FileExistsError`` (a link is not followed:
    the file it points to may be one the user never named)."""
    target = Path(path)
    if target.is_symlink():
        raise FileExistsError(
            errno.EEXIST,
            "is a symbolic link; flexquant does not write through links (give the file itself)",
            str(target),
        )
    if target.is_dir():
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(target))
    if target.exists() and not target.is_file():
        raise FileExistsError(
            errno.EEXIST,
            "is not a regular file (a device, pipe or socket); refusing to replace it",
            str(target),
        )
    return target


class AtomicFile:
    """A new temporary file beside ``path`` (created exclusively, never
    through a link), which :meth:`commit` puts in place with fsync and
    rename, or under another name; :meth:`abort` removes it. ``path`` is
    checked with :func:`writable_target` first."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.target = writable_target(path)
        try:
            fd, tmp = tempfile.mkstemp(
                prefix=f".{self.target.name}.", suffix=".tmp", dir=self.target.parent
            )
        except OSError as e:
            self.blame(e)
            raise
        self.tmp = Path(tmp)
        self.fh: IO[bytes] = os.fdopen(fd, "wb")

    def blame(self, e: BaseException) -> None:
        """Makes ``e``, an OS error that names the temporary file (or no
        file), name the file the caller asked for."""
        if isinstance(e, OSError):
            name = Path(e.filename).name if isinstance(e.filename, str) else ""
            if e.filename is None or name.startswith(f".{self.target.name}."):
                e.filename = str(self.target)

    def commit(self, to: str | os.PathLike[str] | None = None) -> Path:
        """Puts the file at ``path`` (or at ``to``, checked likewise) and
        returns where; on an error the temporary file is removed."""
        try:
            dest = self.target if to is None else writable_target(to)
            self.fh.flush()
            os.fsync(self.fh.fileno())
            self.fh.close()
            os.chmod(self.tmp, _new_file_mode(dest))
            os.replace(self.tmp, dest)
        except BaseException as e:
            self.abort()
            self.blame(e)
            raise
        # The rename is durable once the folder's entry is on disk (best
        # effort: not every file system lets a folder be opened and synced).
        with contextlib.suppress(OSError):
            dfd = os.open(dest.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
        return dest

    def abort(self) -> None:
        """Removes the temporary file; ``path`` is left as it was."""
        with contextlib.suppress(OSError):
            self.fh.close()
        with contextlib.suppress(OSError):
            os.unlink(self.tmp)


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str]) -> Iterator[IO[bytes]]:
    """A binary file object whose content replaces ``path`` when the block
    ends without an exception, atomically (:class:`AtomicFile`). On an
    exception the temporary file is removed and ``path`` is left as it was.
    Only a new name or a regular file is written (:func:`writable_target`),
    checked before anything is written."""
    f = AtomicFile(path)
    try:
        yield f.fh
    except BaseException as e:
        f.abort()
        f.blame(e)
        raise
    f.commit()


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
    except RecursionError:  # tomllib recurses once per level of nested arrays or tables
        raise ConfigFileError(
            f"{what} file {str(p)!r} nests its arrays or tables too deeply to be read "
            f"(Python's recursion limit is {sys.getrecursionlimit()})",
            path=str(p),
            reason="too deep",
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
