"""Writes the fallback inventories of _inventories/ (``python make_inventories.py``).

Each is a Sphinx ``objects.inv`` (version 2) listing the objects of another
project that these pages link to, at the addresses of that project's own
site; conf.py uses one only when the project's own inventory cannot be
fetched. Add a line here when a page links to a new object.
"""

from __future__ import annotations

import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent

# project: [(name, role, page relative to the site's root), ...]
OBJECTS: dict[str, list[tuple[str, str, str]]] = {
    "python": [
        ("float", "py:class", "library/functions.html#float"),
        ("int", "py:class", "library/functions.html#int"),
        ("str", "py:class", "library/stdtypes.html#str"),
        ("dict", "py:class", "library/stdtypes.html#dict"),
        ("tuple", "py:class", "library/stdtypes.html#tuple"),
        ("ValueError", "py:exception", "library/exceptions.html#ValueError"),
        ("MemoryError", "py:exception", "library/exceptions.html#MemoryError"),
        ("KeyboardInterrupt", "py:exception", "library/exceptions.html#KeyboardInterrupt"),
        ("pathlib.Path", "py:class", "library/pathlib.html#pathlib.Path"),
        ("os.PathLike", "py:class", "library/os.html#os.PathLike"),
        # numpydoc links the type words "bool" and "sequence" to these.
        ("bltin-boolean-values", "std:label", "library/stdtypes.html#boolean-type-bool"),
        ("sequence", "std:term", "glossary.html#term-sequence"),
    ],
    "numpy": [
        ("numpy.ndarray", "py:class", "reference/generated/numpy.ndarray.html#numpy.ndarray"),
        (
            "numpy.random.Generator",
            "py:class",
            "reference/random/generator.html#numpy.random.Generator",
        ),
    ],
    "scipy": [
        (
            "scipy.signal.StateSpace",
            "py:class",
            "reference/generated/scipy.signal.StateSpace.html#scipy.signal.StateSpace",
        ),
        (
            "scipy.linalg.expm",
            "py:function",
            "reference/generated/scipy.linalg.expm.html#scipy.linalg.expm",
        ),
    ],
    "matplotlib": [
        ("matplotlib.figure.Figure", "py:class", "api/figure_api.html#matplotlib.figure.Figure"),
        (
            "matplotlib.axes.Axes",
            "py:class",
            "api/_as_gen/matplotlib.axes.Axes.html#matplotlib.axes.Axes",
        ),
    ],
    "pandas": [
        ("pandas.DataFrame", "py:class", "reference/api/pandas.DataFrame.html#pandas.DataFrame"),
        ("pandas.Series", "py:class", "reference/api/pandas.Series.html#pandas.Series"),
    ],
    "xarray": [
        ("xarray.Dataset", "py:class", "generated/xarray.Dataset.html#xarray.Dataset"),
        ("xarray.DataArray", "py:class", "generated/xarray.DataArray.html#xarray.DataArray"),
    ],
    "control": [
        ("control.StateSpace", "py:class", "generated/control.StateSpace.html#control.StateSpace"),
        ("control.lqr", "py:function", "generated/control.lqr.html#control.lqr"),
    ],
}


def write(project: str, objects: list[tuple[str, str, str]]) -> None:
    head = f"# Sphinx inventory version 2\n# Project: {project}\n# Version: \n"
    head += "# The remainder of this file is compressed using zlib.\n"
    body = "".join(
        f"{name} {role} {-1 if role.startswith('std:') else 1} {uri} {name}\n"
        for name, role, uri in objects
    )
    (HERE / f"{project}.inv").write_bytes(head.encode() + zlib.compress(body.encode()))


if __name__ == "__main__":
    for project, objects in OBJECTS.items():
        write(project, objects)
