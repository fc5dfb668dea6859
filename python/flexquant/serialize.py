"""Scenarios as TOML files, and dotted-path edits.

The dict form is the core's schema (:mod:`flexquant.schema`): a component
in a slot of several kinds names it by ``kind`` (``controller = {kind =
"pid", kp = 20.0}``); a field that is None (no quantizer, ``ts`` unset) is
omitted. Callables (a Python control law, a profile given as a function)
cannot be written out and raise a clear error. Files written before the
initial state had kinds (``[initial]`` with ``alpha_poly``...) still load.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from . import config as c
from .schema import set_path

_LEGACY_INITIAL = {"alpha_poly", "alpha_dot_poly", "alpha_nodes", "alpha_dot_nodes"}


def migrate(d: dict[str, Any]) -> dict[str, Any]:
    """A scenario dict of an earlier layout in the present one."""
    init = d.get("initial")
    if isinstance(init, dict) and "kind" not in init:
        d = dict(d)
        legacy = {k: v for k, v in init.items() if k in _LEGACY_INITIAL}
        rest = {k: v for k, v in init.items() if k not in _LEGACY_INITIAL}
        if legacy or not rest:
            d["initial"] = c.InitialState(**init)
    return d


def scenario_to_dict(sc: c.Scenario) -> dict[str, Any]:
    """Nested plain dict of a scenario (the TOML layout)."""
    return sc.to_dict()


def scenario_from_dict(d: dict[str, Any]) -> c.Scenario:
    """Inverse of :func:`scenario_to_dict`; unknown fields and kinds raise."""
    return c.Scenario.from_dict(d)


def save_toml(sc: c.Scenario, path: str | Path) -> None:
    import tomli_w

    Path(path).write_text(tomli_w.dumps(sc.to_dict()))


def load_toml(path: str | Path) -> c.Scenario:
    return c.Scenario.from_dict(tomllib.loads(Path(path).read_text()))


def set_paths(sc: c.Scenario, changes: dict[str, Any]) -> c.Scenario:
    """Several dotted-path changes at once (see :func:`flexquant.schema.set_path`)."""
    for path, value in changes.items():
        sc = set_path(sc, path, value)
    return sc


__all__ = [
    "load_toml",
    "migrate",
    "save_toml",
    "scenario_from_dict",
    "scenario_to_dict",
    "set_paths",
]
