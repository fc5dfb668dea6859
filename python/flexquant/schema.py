"""The configuration schema as Python sees it: typed mirrors of the core's.

The Rust core owns every component's fields, defaults, allowed values and
docs (``fm_core::schema``). A Python class mirrors one core component by
subclassing its slot's base with the core's ``kind``::

    class PIDController(Controller, kind="pid"):
        kp: float = CORE
        ki: float = CORE
        kd: float = CORE

and is then a frozen dataclass whose defaults (``CORE``), docstring section
"Parameters" and checks come from the core: construction reads every field there, so
``PIDController(kp="abc")`` raises
:class:`~flexquant.errors.InvalidParameterError` naming ``controller.kp``;
allowed values are checked by :meth:`Component.validate` and by every run.
Converting to and from the dict/TOML layout is generic (:func:`to_dict`,
:func:`from_dict`), as are dotted-path edits (:func:`set_path`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import inspect
from collections.abc import Callable, Iterator, Mapping
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar, cast, dataclass_transform

import numpy as np

from . import _core
from .errors import InvalidParameterError, invalid

if TYPE_CHECKING:
    from ._core import _SchemaEntry

#: The core's catalogue: (slot, kind) -> {slot, kind, doc, fields, default}.
CATALOG: dict[tuple[str, str], _SchemaEntry] = {(e["slot"], e["kind"]): e for e in _core.schema()}


class _CoreDefault:
    """Marks a field whose default the core holds."""

    def __repr__(self) -> str:
        return "CORE"


#: Default of a mirrored field: filled in from the core's catalogue.
CORE: Any = _CoreDefault()

C = TypeVar("C", bound="Component")

#: slot -> a function reading a table of an earlier layout (registered by
#: the slot's module; tables of the present layout pass unchanged).
MIGRATIONS: dict[str, Callable[[Mapping[str, Any]], Any]] = {}


def frozen(v: Any) -> Any:
    """A plain value as a component stores it: lists and arrays as tuples
    (so that configs are hashable and compare equal), numpy scalars as
    Python numbers; callables and other objects as they are."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, list | tuple):
        return tuple(frozen(x) for x in v)
    return v


def short(v: Any) -> str:
    """``repr(v)``, cut to 60 characters for a message."""
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def plain(v: Any, path: str, resolve: Callable[[str, Any], Any] | None = None) -> Any:
    """A field value in the dict/TOML layout. Callables go through
    ``resolve`` (which evaluates them on the grid for a run), or are refused:
    they cannot be written to a file."""
    if isinstance(v, Component):
        with named_at(v.slot, path):
            return v.to_dict(resolve)
    if callable(v):
        if resolve is None:
            raise invalid(path, "(a function)", "a callable cannot be written to a file")
        return resolve(path, v)
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, list | tuple):
        return [plain(x, f"{path}.{i + 1}", resolve) for i, x in enumerate(v)]
    if isinstance(v, Mapping):
        return {k: plain(x, f"{path}.{k}" if path else k, resolve) for k, x in v.items()}
    return v


def _parameters_doc(entry: _SchemaEntry) -> str:
    if not entry["fields"]:
        return ""
    lines = ["", "Parameters", "----------"]
    for f in entry["fields"]:
        lines.append(f"{f['name']}")
        text = f["doc"].strip()
        allowed = f["allowed"]
        if f["rule"]["rule"] not in ("any",):
            for words in ("must be ", "must lie in ", "must "):
                allowed = allowed.removeprefix(words)
            text = f"{text} Allowed: {allowed}."
        lines.append(f"    {text} Default: {entry['default'][f['name']]!r}.")
    return "\n".join(lines)


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field,))
class Component:
    """Base of every configuration class. Subclass a slot's base with
    ``kind=...`` (the core's tag) to mirror a core component; see the module
    docs."""

    slot: ClassVar[str] = ""
    kind: ClassVar[str | None] = None
    #: slot -> kind -> class, for every mirrored component.
    registry: ClassVar[dict[str, dict[str, type[Component]]]] = {}
    #: The slot of each field not named by its slot (``link`` holds a
    #: ``plant``; ``joints`` a sequence of ``joint``).
    field_slots: ClassVar[dict[str, str]] = {}

    if TYPE_CHECKING:
        # Each mirror is made a dataclass by __init_subclass__ (and
        # PythonController by its decorator): dataclasses.fields/replace apply.
        __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]

    def __init__(self, *_args: Any, **_kwargs: Any) -> None:
        # Only a slot's base has this __init__ (each kind's is its
        # dataclass's): it is not a component by itself.
        kinds = ", ".join(c.__name__ for c in kinds_of(self.slot).values())
        raise TypeError(
            f"{type(self).__name__} is the base of the {self.slot or 'scenario'} kinds; "
            f"build one of them: {kinds}"
        )

    def __init_subclass__(cls, slot: str | None = None, kind: str | None = None, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if slot is not None:
            cls.slot = slot
        if kind is None:
            return
        cls.kind = kind
        entry = CATALOG.get((cls.slot, kind))
        if entry is None:
            raise TypeError(f"{cls.__name__}: the core has no kind {kind!r} in slot {cls.slot!r}")
        core_names = [f["name"] for f in entry["fields"]]
        own = [
            n
            for n, t in cls.__dict__.get("__annotations__", {}).items()
            if "ClassVar" not in str(t)
        ]
        if sorted(own) != sorted(core_names):
            raise TypeError(
                f"{cls.__name__} mirrors {cls.slot}.{kind} of the core, whose fields are "
                f"{core_names}; the class declares {own}"
            )
        for name in core_names:
            if cls.__dict__.get(name) is CORE:
                default = frozen(entry["default"][name])
                slot = cls.slot_of(name)
                if isinstance(default, dict) and slot is not None:
                    factory = functools.partial(from_dict, slot, default)
                    setattr(cls, name, dataclasses.field(default_factory=factory))
                elif isinstance(default, tuple) and slot is not None:
                    # A sequence of components (the two-link arm's joints).
                    factory = functools.partial(components_of, slot, default)
                    setattr(cls, name, dataclasses.field(default_factory=factory))
                elif isinstance(default, dict):
                    # A table of names (an expression law's params): a fresh copy each.
                    setattr(cls, name, dataclasses.field(default_factory=default.copy))
                else:
                    setattr(cls, name, default)
        # cleandoc: the summary's indentation (the core's text keeps the space
        # after `///`) must match the unindented Parameters section.
        summary = inspect.cleandoc(cls.__doc__ or entry["doc"])
        cls.__doc__ = summary + "\n" + _parameters_doc(entry)
        dataclasses.dataclass(frozen=True)(cls)
        Component.registry.setdefault(cls.slot, {})[kind] = cls

    @classmethod
    def slot_of(cls, name: str) -> str | None:
        """The slot of the component (or sequence of components) the field
        ``name`` holds, or None for a plain value."""
        slot = cls.field_slots.get(name, name)
        return slot if slot in Component.registry else None

    # ------------------------------------------------------------ checking

    def __post_init__(self) -> None:
        if self.kind is None:
            raise TypeError(f"{type(self).__name__} is a slot base; use one of its kinds")
        self._normalise()

    def _core_fields(self) -> list[str]:
        return [f["name"] for f in CATALOG[(self.slot, str(self.kind))]["fields"]]

    def _deferred(self, name: str, v: Any) -> bool:
        """A nodal field given as a function of z or a constant: evaluated
        on the grid when the scenario runs."""
        if not (callable(v) or isinstance(v, int | float | np.number)) or isinstance(v, bool):
            return False
        return any(
            f["name"] == name and f["rule"]["rule"] == "nodal"
            for f in CATALOG[(self.slot, str(self.kind))]["fields"]
        )

    def _normalise(self, ranges: bool = False) -> None:
        """Reads every field in the core (types; with ``ranges`` also the
        allowed values) and stores the normalised values, after checking
        that each field of a component holds one of its slot's kinds."""
        self._check_components()
        names = self._core_fields()
        given: dict[str, Any] = {}
        for name in names:
            v = getattr(self, name)
            if isinstance(v, Component) or _components(v):
                continue  # checked by its own class
            if self._deferred(name, v):
                if not callable(v):  # a constant, evaluated on the grid
                    object.__setattr__(self, name, frozen(v))
                continue
            given[name] = plain(v, self._path(name))
        if self.slot == "":
            out = _core.check(given, ranges)
        else:
            table = dict(given)
            if self.kind:
                table["kind"] = self.kind
            out = _core.check({self.slot: table}, ranges)[self.slot]
        for name in given:
            object.__setattr__(self, name, frozen(out[name]))

    def _check_components(self) -> None:
        """Each field that holds a component (:meth:`slot_of`) holds one of
        its slot's kinds, or None where the core's default is absent (an
        optional stage); a sequence of components is its class's to check."""
        defaults = CATALOG[(self.slot, str(self.kind))]["default"]
        for name in self._core_fields():
            slot = self.slot_of(name)
            v = getattr(self, name)
            optional = defaults.get(name) is None
            if slot is None or (v is None and optional) or isinstance(defaults.get(name), list):
                continue
            if not (isinstance(v, Component) and v.slot == slot):
                names = ", ".join(sorted(c.__name__ for c in kinds_of(slot).values()))
                allowed = f"must be one of {names}" + (" or None" if optional else "")
                raise invalid(self._path(name), short(v), allowed)

    @classmethod
    def _path(cls, name: str) -> str:
        """The path of the field ``name`` in errors: under the slot's name,
        bare for a whole model (a scenario, an arm)."""
        return f"{cls.slot}.{name}" if cls.slot else name

    def validate(self: C) -> C:
        """Checks every field against its allowed values in the core (a run
        does this too); returns self. Types are checked when the object is
        built."""
        self._normalise(ranges=True)
        return self

    # ------------------------------------------------------------ dict form

    def to_dict(self, resolve: Callable[[str, Any], Any] | None = None) -> dict[str, Any]:
        """The dict/TOML layout: fields by name (absent ones omitted), the
        ``kind`` first for a slot of several kinds."""
        out: dict[str, Any] = {}
        if self.kind:
            out["kind"] = self.kind
        for name in self._core_fields():
            v = getattr(self, name)
            if v is None:
                continue
            if self._deferred(name, v) and (resolve is not None or not callable(v)):
                out[name] = resolve(self._path(name), v) if resolve is not None else v
            else:
                out[name] = plain(v, self._path(name), resolve)
        return out

    def replace(self: C, **changes: Any) -> C:
        """A copy with fields changed; an unknown field is refused naming it
        and the known ones."""
        known = [f.name for f in dataclasses.fields(self)]
        for name in changes:
            if name not in known:
                reason = f"is not a known field (known: {', '.join(known)})"
                raise invalid(self._path(name), "(given)", reason)
        return dataclasses.replace(self, **changes)


def kinds_of(slot: str) -> dict[str, type[Component]]:
    """The mirrored kinds of a slot.

    Parameters
    ----------
    slot : str
        ``"controller"``, ``"quantizer"``, ``"drive"``, ... (``""``: the scenario).

    Returns
    -------
    dict
        Kind name to its configuration class; empty for an unknown slot.
    """
    return Component.registry.get(slot, {})


def from_dict(slot: str, d: Any) -> Any:
    """The component at ``slot`` from its dict/TOML form; unknown kinds and
    fields are refused naming the dotted path.

    Parameters
    ----------
    slot : str
        The component's slot (``""`` for a whole scenario).
    d : mapping
        Its table, as TOML gives it (``{"kind": "pid", "kp": 20.0}``).

    Returns
    -------
    Component
    """
    if not isinstance(d, Mapping):
        raise invalid(slot or "scenario", repr(d), "must be a table")
    if slot in MIGRATIONS:
        d = MIGRATIONS[slot](d)
        if isinstance(d, Component):
            return d
    kinds = kinds_of(slot)
    if "" in kinds:
        cls = kinds[""]
        body = dict(d)
    else:
        if "kind" not in d:
            raise invalid(f"{slot}.kind", "(absent)", f"must be one of {', '.join(kinds)}")
        kind = d["kind"]
        if not isinstance(kind, str) or kind not in kinds:
            raise invalid(f"{slot}.kind", repr(kind), f"must be one of {', '.join(kinds)}")
        cls = kinds[kind]
        body = {k: v for k, v in d.items() if k != "kind"}
    known = [f.name for f in dataclasses.fields(cls)]
    for key in body:
        if key not in known:
            raise invalid(
                cls._path(key), "(given)", f"is not a known field (known: {', '.join(known)})"
            )
    kwargs = {}
    for key, v in body.items():
        field_slot = cls.slot_of(key)
        if field_slot is None:
            kwargs[key] = v
            continue
        # A nested component's errors name it where it sits (``joints.2.theta_d``).
        where = cls._path(key)
        if isinstance(v, Mapping):
            with named_at(field_slot, where):
                v = from_dict(field_slot, v)
        elif isinstance(v, list | tuple):
            v = components_of(field_slot, v, where)
        kwargs[key] = v
    return cls(**kwargs)


def components_of(slot: str, items: Any, path: str = "") -> tuple[Any, ...]:
    """A sequence of the components at ``slot``, each a component or its
    table; with ``path`` (``"joints"``) an error in the i-th names it there
    (``joints.2.theta_d``)."""
    out = []
    for i, x in enumerate(items, start=1):
        with named_at(slot, f"{path}.{i}" if path else ""):
            out.append(x if isinstance(x, Component) else from_dict(slot, x))
    return tuple(out)


def _components(v: Any) -> bool:
    """Whether ``v`` is a non-empty sequence of components."""
    return isinstance(v, tuple) and bool(v) and all(isinstance(x, Component) for x in v)


# ---------------------------------------------------------- dotted paths


def set_path(obj: C, path: str, value: Any) -> C:
    """A copy of ``obj`` with the field at dotted ``path`` set to ``value``
    (``"controller.kp"``, ``"plant.EI"``, ``"controller.mu.3"`` for the
    third element, 1-based). Setting a ``kind`` replaces the component by
    that kind's defaults; a table (dict) given for a component is read as
    its dict form.

    Parameters
    ----------
    obj : Component
        A scenario or any component.
    path : str
        The dotted path below ``obj``.
    value : object
        The new value.

    Returns
    -------
    Component
        The changed copy; ``obj`` itself is not changed.
    """
    # _set rebuilds obj's own class, except that a top-level "kind" of a slot
    # component gives that slot's other kind.
    return cast(C, _set(obj, path.split("."), value, path, []))


def set_paths(obj: C, changes: Mapping[str, Any]) -> C:
    """Several dotted-path changes at once, in order (see :func:`set_path`).

    Parameters
    ----------
    obj : Component
        A scenario or any component.
    changes : mapping
        Dotted path to new value.

    Returns
    -------
    Component
        The changed copy.
    """
    for path, value in changes.items():
        obj = set_path(obj, path, value)
    return obj


def _set(node: Any, parts: list[str], value: Any, path: str, done: list[str]) -> Any:
    # A component names its fields under its slot (``controller.kp``); the
    # error names them where the user put it (``joints.2.controller.kp``).
    slot = node.slot if isinstance(node, Component) else ""
    with named_at(slot, ".".join(done), mark=True):
        return _set_in(node, parts, value, path, done)


@contextlib.contextmanager
def named_at(slot: str, path: str, mark: bool = False) -> Iterator[None]:
    """Within it, an :class:`InvalidParameterError` naming a field of the
    component at ``slot`` (``slot.x``) is raised naming the same field at
    ``path`` (``path.x``); one naming another, or placed already, passes
    as it is, as does every error when ``slot`` or ``path`` is empty (the
    component sits at the top). With ``mark`` the error is placed for good:
    the components around it leave its name alone."""
    try:
        yield
    except InvalidParameterError as e:
        name = str(getattr(e, "name", ""))
        own = name == slot or name.startswith(f"{slot}.")
        if not (slot and path and own) or getattr(e, "_placed", False):
            raise
        value, reason = getattr(e, "value", None), str(getattr(e, "reason", ""))
        placed = invalid(path + name[len(slot) :], value, reason)
        if mark:
            placed._placed = True  # type: ignore[attr-defined]
        raise placed from None


def _set_in(node: Any, parts: list[str], value: Any, path: str, done: list[str]) -> Any:
    here = ".".join(done)
    head, rest = parts[0], parts[1:]
    if isinstance(node, Component):
        if head == "kind" and not rest and node.slot:
            kinds = kinds_of(node.slot)
            if not isinstance(value, str) or value not in kinds or value == "":
                raise invalid(path, repr(value), f"must be one of {', '.join(kinds)}")
            return kinds[value]()
        names = [f.name for f in dataclasses.fields(node)]
        if head not in names:
            raise invalid(path, repr(value), f"no such field (known: {', '.join(names)})")
        current = getattr(node, head)
        field_slot = type(node).slot_of(head)
        if rest and current is None and field_slot is not None:
            # An absent stage: set its kind, or a field of its only kind.
            kinds = kinds_of(field_slot)
            if rest == ["kind"]:
                new = _set(next(iter(kinds.values()))(), rest, value, path, [*done, head])
            elif len(kinds) == 1:
                new = _set(next(iter(kinds.values()))(), rest, value, path, [*done, head])
            else:
                raise invalid(
                    path, repr(value), f"`{'.'.join([*done, head])}` is not set: set its kind first"
                )
        elif rest:
            if current is None:
                raise invalid(path, repr(value), f"`{'.'.join([*done, head])}` is not set here")
            new = _set(current, rest, value, path, [*done, head])
        elif field_slot is not None and isinstance(value, Mapping):
            with named_at(field_slot, ".".join([*done, head]), mark=True):
                new = from_dict(field_slot, value)
        else:
            new = value
        return dataclasses.replace(node, **{head: new})
    if isinstance(node, Mapping):
        if head not in node:
            known = ", ".join(map(str, node)) or "none"
            raise invalid(path, repr(value), f"`{here}` has no entry `{head}` (known: {known})")
        table = dict(node)
        table[head] = _set(node[head], rest, value, path, [*done, head]) if rest else value
        return table
    if isinstance(node, tuple):
        if not (head.isascii() and head.isdigit()) or not 1 <= int(head) <= len(node):
            raise invalid(path, repr(value), f"`{here}` takes an index 1..{len(node)}")
        i = int(head) - 1
        items = list(node)
        items[i] = _set(items[i], rest, value, path, [*done, head]) if rest else value
        return tuple(items)
    raise invalid(path, repr(value), f"`{here}` has no field `{head}`")


def choices(slot: str, kind: str, field: str) -> tuple[str, ...]:
    """The names a field of the core admits (its rule ``one_of``).

    Parameters
    ----------
    slot : str
        The component's slot (``"quantizer"``; ``""`` for the scenario itself).
    kind : str
        The kind within the slot (``""`` for a slot with one kind).
    field : str
        The field's name.

    Returns
    -------
    tuple of str

    Raises
    ------
    KeyError
        When the core has no such field.

    Examples
    --------
    >>> from flexquant.schema import choices
    >>> choices("", "", "scheme")
    ('implicit', 'explicit', 'exponential')
    """
    for f in CATALOG[(slot, kind)]["fields"]:
        if f["name"] == field:
            return tuple(f["rule"]["names"])
    raise KeyError(f"{slot}.{kind}.{field}")


__all__ = [
    "CATALOG",
    "CORE",
    "Component",
    "InvalidParameterError",
    "choices",
    "from_dict",
    "kinds_of",
    "set_path",
    "set_paths",
]
