"""Every public function and class documents its parameters (numpydoc style).

For each function and class named in ``flexquant.__all__`` and in the
``__all__`` of the public submodules it lists (or, for a submodule without
one, each it defines under a public name), the names in the docstring's
``Parameters`` section must be exactly the names of the signature: none
missing, none documented that the signature does not take. A dataclass or a
named tuple may document its fields under ``Attributes`` instead. The checker
is exercised on deliberately wrong docstrings first, so that a checker that
stopped finding anything would fail here too.
"""

from __future__ import annotations

import dataclasses
import inspect
import types
from collections.abc import Callable, Iterator
from typing import Any

import flexquant as fq
import pytest

numpydoc = pytest.importorskip("numpydoc.docscrape", reason="numpydoc is not installed")


def _documented(obj: Any, section: str) -> set[str]:
    doc = inspect.getdoc(obj) or ""
    names: set[str] = set()
    for p in numpydoc.NumpyDocString(doc)[section]:
        # "a, b : float" documents two names; "*args" and "**kwargs" keep no stars.
        for name in p.name.split(","):
            if name.strip():
                names.add(name.strip().lstrip("*"))
    return names


def _signature_names(obj: Any) -> list[str]:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    # A leading underscore marks a private field (a dataclass's cached internals).
    return [n for n in sig.parameters if n not in ("self", "cls") and not n.startswith("_")]


def problems(obj: Any) -> list[str]:
    """What is wrong with ``obj``'s parameter documentation (empty when nothing)."""
    wanted = _signature_names(obj)
    documented = _documented(obj, "Parameters")
    attributes: set[str] = set()
    if inspect.isclass(obj):
        if not documented and obj.__init__ is not object.__init__:
            documented = _documented(obj.__init__, "Parameters")
        if hasattr(obj, "__dataclass_fields__") or hasattr(obj, "_fields"):
            # A dataclass's or named tuple's fields are its parameters;
            # "Attributes" may also list its properties.
            attributes = _documented(obj, "Attributes")
    out = [
        f"parameter {n!r} is not documented"
        for n in wanted
        if n not in documented and n not in attributes
    ]
    out += [f"documented {n!r} is not a parameter" for n in sorted(documented - set(wanted))]
    out += [
        f"documented attribute {n!r} does not exist"
        for n in sorted(attributes - set(wanted))
        if not hasattr(obj, n)
    ]
    if not (inspect.getdoc(obj) or "").strip():
        out.append("no docstring")
    return out


def public_objects() -> Iterator[tuple[str, Any]]:
    seen: set[int] = set()
    modules: list[tuple[str, types.ModuleType]] = [("flexquant", fq)]
    for name in fq.__all__:
        value = getattr(fq, name)
        if isinstance(value, types.ModuleType):
            modules.append((f"flexquant.{name}", value))
    for prefix, mod in modules:
        # A module without __all__ publishes what it defines under a public name.
        names = getattr(mod, "__all__", None)
        if names is None:
            names = [
                n
                for n, v in vars(mod).items()
                if not n.startswith("_") and getattr(v, "__module__", None) == mod.__name__
            ]
        for name in names:
            value = getattr(mod, name)
            if isinstance(value, types.ModuleType) or id(value) in seen:
                continue
            if inspect.isclass(value) or inspect.isfunction(value) or inspect.isbuiltin(value):
                seen.add(id(value))
                yield f"{prefix}.{name}", value


PUBLIC = dict(public_objects())


def test_the_list_is_not_empty():
    assert len(PUBLIC) > 40
    assert "flexquant.simulate" in PUBLIC and "flexquant.Scenario" in PUBLIC


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_parameters_are_documented(name: str) -> None:
    found = problems(PUBLIC[name])
    assert not found, f"{name}: " + "; ".join(found)


# The checker itself, on docstrings that are wrong in each way it looks for.


def _missing(a: int, b: int) -> int:
    """Adds.

    Parameters
    ----------
    a : int
        First.
    """
    return a + b


def _extra(a: int) -> int:
    """Returns a.

    Parameters
    ----------
    a : int
        First.
    c : int
        Not a parameter.
    """
    return a


def _stars(*values: int, **options: int) -> None:
    """Takes anything.

    Parameters
    ----------
    *values : int
        Positional.
    **options : int
        Keywords.
    """


class _Thing:
    """A class whose constructor misses one name.

    Parameters
    ----------
    x : float
        The x.
    """

    def __init__(self, x: float, y: float) -> None:
        self.x, self.y = x, y


@dataclasses.dataclass
class _Record:
    """A dataclass documenting a field that is not there.

    Attributes
    ----------
    a : int
        The a.
    b : int
        Not a field.
    twice : int
        A property.
    """

    a: int

    @property
    def twice(self) -> int:
        return 2 * self.a


@pytest.mark.parametrize(
    ("obj", "expected"),
    [
        (_missing, ["parameter 'b' is not documented"]),
        (_extra, ["documented 'c' is not a parameter"]),
        (_stars, []),
        (_Thing, ["parameter 'y' is not documented"]),
        (_Record, ["documented attribute 'b' does not exist"]),
        (lambda q: q, ["parameter 'q' is not documented", "no docstring"]),
    ],
)
def test_the_checker_finds_what_is_wrong(obj: Callable[..., Any], expected: list[str]) -> None:
    assert problems(obj) == expected
