"""SimResult is built from the core's signal table (`_core.signals()`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import flexquant as fq
import numpy as np
from flexquant import _core
from flexquant.simulate import SIGNALS


def test_result_fields_units_and_docs_come_from_the_core_table() -> None:
    table = _core.signals()
    assert [s.name for s in SIGNALS] == [d["name"] for d in table]
    fields = {f.name for f in dataclasses.fields(fq.SimResult)}
    assert {s.name for s in SIGNALS} <= fields
    doc = " ".join(fq.SimResult.__doc__.split())
    for s in SIGNALS:
        assert s.shape in {"scalar", "vector", "profile", "energy_balance"}
        assert f"{s.name} : " in doc
        assert s.doc in doc
        assert bool(s.components) == (s.shape == "vector")
    assert fq.SimResult.signals == SIGNALS


def test_shapes_units_columns_and_components() -> None:
    sc = fq.Scenario(
        t_end=0.05, dt=1e-3, stride=5, controller=fq.ProposedController(), energy_balance=True
    )
    res = fq.simulate(sc)
    n_t = len(res.t)
    for s in SIGNALS:
        v = getattr(res, s.name)
        want = {
            "scalar": (n_t,),
            "energy_balance": (n_t,),
            "vector": (n_t, len(s.components)),
            "profile": (n_t, sc.n_nodes + 1),
        }[s.shape]
        assert v.shape == want, s.name
        unit = res.command_unit if s.unit == "command" else s.unit
        assert res.units[s.name] == unit
        for k, c in enumerate(s.components):
            np.testing.assert_array_equal(getattr(res, c), v[:, k])
            assert res.units[c] == unit
    assert res.units["tip"] == "m"
    # The commands are in the drive's input unit: N m here, volts on a motor.
    assert res.command_unit == "N m" and res.units["u_d"] == "N m"
    motor = fq.simulate(sc.replace(drive=fq.MotorDrive()))
    assert motor.units["u_d"] == motor.units["v_mean"] == "V"
    assert motor.units["tau"] == "N m"
    np.testing.assert_array_equal(res.e1_hat, res.estimates[:, 0])
    df = res.to_pandas()
    want_cols = [s.name for s in SIGNALS if s.shape == "scalar" and s.name != "t"]
    want_cols += [c for s in SIGNALS for c in s.components]
    assert set(df.columns) == set(want_cols)
    assert df.index.name == "t"
    off = fq.simulate(sc.replace(store_profile=False, energy_balance=False))
    assert off.alpha.shape == (n_t, 0) and off.work_tau.shape == (0,)


def test_the_type_checkers_simresult_lists_every_field_and_nothing_else():
    # The TYPE_CHECKING class of simulate.py names each signal, so that mypy refuses a
    # misspelt one (it had a __getattr__ that accepted res.thetaa); here it is held to the
    # runtime class built from the core's table.
    import ast
    import importlib

    simulate = importlib.import_module("flexquant.simulate")

    tree = ast.parse(Path(simulate.__file__).read_text())
    stub = next(
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef) and node.name == "SimResult"
    )
    declared = {n.target.id for n in stub.body if isinstance(n, ast.AnnAssign)}
    assert not any(isinstance(n, ast.FunctionDef) and n.name == "__getattr__" for n in stub.body)
    runtime = {f.name for f in dataclasses.fields(fq.SimResult)}
    components = {c for s in simulate.SIGNALS for c in s.components}
    assert declared == runtime | components
