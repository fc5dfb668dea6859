"""Scenarios as plain nested dicts and TOML files, and dotted-path edits.

The dict form names each union-typed field's class by its ``kind`` (for
example ``controller = {kind = "pid", kp = 20.0, ...}``); a field that is None
(no quantizer, ``ts`` unset) is omitted. Callables (a Python control law, a
profile given as a function) cannot be written out and raise a clear error.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from . import config as c
from .errors import InvalidParameterError

_UNIONS: dict[str, dict[str, type]] = {
    "disturbance": {
        k.kind: k
        for k in (c.NoDisturbance, c.SineDisturbance, c.SeparableDisturbance, c.FieldDisturbance)
    },
    "controller": {
        k.kind: k
        for k in (
            c.NoControl,
            c.OpenLoop,
            c.PIDController,
            c.AdaptiveController,
            c.ProposedController,
        )
    },
    "quantizer": {
        k.kind: k for k in (c.HysteresisQuantizer, c.LogarithmicQuantizer, c.UniformQuantizer)
    },
}
_PLAIN: dict[str, type] = {
    "plant": c.PlantParams,
    "initial": c.InitialState,
    "dead_zone": c.DeadZone,
}


def _plain_value(v: Any, path: str) -> Any:
    if callable(v):
        raise InvalidParameterError(
            f"invalid parameter `{path}`: a callable cannot be written to a file", name=path
        )
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, tuple):
        return list(v)
    return v


def _obj_to_dict(obj: Any, path: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    kind = getattr(type(obj), "kind", None)
    if path in _UNIONS:
        out["kind"] = kind
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if v is not None:
            out[f.name] = _plain_value(v, f"{path}.{f.name}")
    return out


def scenario_to_dict(sc: c.Scenario) -> dict[str, Any]:
    """Nested plain dict of a scenario (the TOML layout)."""
    if isinstance(sc.controller, c.PythonController):
        raise InvalidParameterError(
            "invalid parameter `controller`: a PythonController cannot be written to a file",
            name="controller",
        )
    out: dict[str, Any] = {}
    for f in dataclasses.fields(sc):
        v = getattr(sc, f.name)
        if v is None:
            continue
        if dataclasses.is_dataclass(v):
            out[f.name] = _obj_to_dict(v, f.name)
        else:
            out[f.name] = _plain_value(v, f.name)
    return out


def _build(cls: type, d: dict[str, Any], path: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(d) - names - {"kind"}
    if unknown:
        bad = sorted(unknown)[0]
        raise InvalidParameterError(
            f"invalid parameter `{path}.{bad}`: unknown field for {cls.__name__} "
            f"(known: {', '.join(sorted(names))})",
            name=f"{path}.{bad}",
        )
    # Sequences are stored as tuples so that configs stay hashable and compare equal.
    kwargs = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k != "kind"}
    return cls(**kwargs)


def scenario_from_dict(d: dict[str, Any]) -> c.Scenario:
    """Inverse of :func:`scenario_to_dict`; unknown fields and kinds raise."""
    fields = {f.name for f in dataclasses.fields(c.Scenario)}
    kwargs: dict[str, Any] = {}
    for key, v in d.items():
        if key not in fields:
            raise InvalidParameterError(
                f"invalid parameter `{key}`: unknown scenario field", name=key
            )
        if key in _UNIONS:
            if not isinstance(v, dict) or "kind" not in v:
                raise InvalidParameterError(
                    f"invalid parameter `{key}`: needs a table with a `kind`", name=key
                )
            kinds = _UNIONS[key]
            if v["kind"] not in kinds:
                raise InvalidParameterError(
                    f"invalid parameter `{key}.kind` = {v['kind']!r}: one of {sorted(kinds)}",
                    name=f"{key}.kind",
                )
            kwargs[key] = _build(kinds[v["kind"]], v, key)
        elif key in _PLAIN:
            if not isinstance(v, dict):
                raise InvalidParameterError(f"invalid parameter `{key}`: needs a table", name=key)
            kwargs[key] = _build(_PLAIN[key], v, key)
        else:
            kwargs[key] = v
    return c.Scenario(**kwargs)


def save_toml(sc: c.Scenario, path: str | Path) -> None:
    import tomli_w

    Path(path).write_text(tomli_w.dumps(scenario_to_dict(sc)))


def load_toml(path: str | Path) -> c.Scenario:
    return scenario_from_dict(tomllib.loads(Path(path).read_text()))


def set_path(sc: c.Scenario, path: str, value: Any) -> c.Scenario:
    """A copy of ``sc`` with the field at dotted ``path`` (e.g. ``"controller.kp"``,
    ``"plant.EI"``, ``"controller.mu.3"`` for mu3) set to ``value``."""
    return set_paths(sc, {path: value})


def set_paths(sc: c.Scenario, changes: dict[str, Any]) -> c.Scenario:
    """Several dotted-path changes at once (see :func:`set_path`)."""
    d = scenario_to_dict(sc)
    for path, value in changes.items():
        parts = path.split(".")
        node: Any = d
        for i, p in enumerate(parts[:-1]):
            if not isinstance(node, dict) or p not in node:
                raise InvalidParameterError(
                    f"invalid parameter `{path}`: `{'.'.join(parts[: i + 1])}` is not set "
                    "in this scenario",
                    name=path,
                )
            node = node[p]
        last = parts[-1]
        if isinstance(node, list):
            idx = int(last) - 1 if last.isdigit() else -1
            if not 0 <= idx < len(node):
                raise InvalidParameterError(
                    f"invalid parameter `{path}`: index must be 1..{len(node)}", name=path
                )
            node[idx] = value
        elif isinstance(node, dict) and (last in node or _settable(d, parts)):
            node[last] = value
        else:
            raise InvalidParameterError(f"invalid parameter `{path}`: no such field", name=path)
    return scenario_from_dict(d)


def _settable(d: dict[str, Any], parts: list[str]) -> bool:
    """Fields that are omitted because they are None (e.g. ``ts``) may be set."""
    if len(parts) == 1:
        return parts[0] in {f.name for f in dataclasses.fields(c.Scenario)}
    return False
