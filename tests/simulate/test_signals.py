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
        assert s.shape in {"scalar", "profile", "energy_balance"}
        assert f"{s.name} : " in doc
        assert s.doc in doc
    assert fq.SimResult.signals == SIGNALS


def test_shapes_units_columns_and_declared_outputs() -> None:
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
            "profile": (n_t, sc.n_nodes + 1),
        }[s.shape]
        assert v.shape == want, s.name
        unit = res.command_unit if s.unit == "command" else s.unit
        assert res.units[s.name] == unit
    # The proposed law's outputs: one column each, with its unit.
    assert [s.name for s in res.declared] == ["u_a", "e1_hat", "I_hat", "r_hat", "T_hat"]
    for s in res.declared:
        assert res.outputs[s.name].shape == (n_t,) and res.units[s.name] == s.unit
        assert getattr(res, s.name) is res.outputs[s.name]
    assert res.units["I_hat"] == "kg m^2" and res.units["u_a"] == "rad/s"
    assert res.units["tip"] == "m"
    # The commands are in the drive's input unit: N m here, volts on a motor.
    assert res.command_unit == "N m" and res.units["u_d"] == "N m"
    motor = fq.simulate(sc.replace(drive=fq.MotorDrive()))
    assert motor.units["u_d"] == motor.units["v_mean"] == "V"
    assert motor.units["tau"] == "N m"
    df = res.to_pandas()
    want_cols = [s.name for s in SIGNALS if s.shape == "scalar" and s.name != "t"]
    want_cols += [s.name for s in res.declared]
    assert list(df.columns) == want_cols
    np.testing.assert_array_equal(df["T_hat"].to_numpy(), res.outputs["T_hat"])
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
    assert declared == runtime


def test_a_law_with_states_of_its_own_records_a_named_column_each() -> None:
    """A law declares its outputs when it is built: an expression law with
    three states records three columns under their names, which flow into
    the frame, xarray and the files."""
    law = fq.ExpressionController(
        command="-20*(theta - theta_d) - 5*theta_dot - 0.1*(a + b + c)",
        defs={"e": "theta - theta_d"},
        states={"a": ("e", 0.0), "b": ("-b + e", 0.5), "c": ("theta_dot - 2*c", -1.0)},
    )
    res = fq.simulate(fq.Scenario(t_end=0.2, theta_d=0.2, controller=law))
    assert [s.name for s in res.declared] == ["a", "b", "c"]
    assert [float(res.outputs[n][0]) for n in "abc"] == [0.0, 0.5, -1.0]
    assert all(np.all(np.isfinite(v)) and v[-1] != v[0] for v in res.outputs.values())
    assert {"a", "b", "c"} <= set(res.to_pandas().columns)
    assert {"a", "b", "c"} <= set(res.to_xarray().data_vars)


def test_an_output_named_as_a_plant_signal_is_refused_naming_the_component() -> None:
    import pytest

    law = fq.ExpressionController(command="-energy", states={"energy": ("-energy", 1.0)})
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.simulate(fq.Scenario(t_end=0.01, controller=law))
    assert ei.value.name == "controller" and "energy" in str(ei.value)
    py = fq.PythonController(lambda m, x: 0.0, rates=lambda m, x: (0.0,), states={"z": 0.0})
    with pytest.raises(fq.InvalidParameterError, match="a field of the run's result"):
        fq.simulate(fq.Scenario(t_end=0.01, controller=py))


def test_validate_refuses_an_output_name_as_the_run_does_and_blames_the_law() -> None:
    import pytest

    law = fq.ExpressionController(
        command="-tip_measured", states={"tip_measured": ("-tip_measured", 1.0)}
    )
    sc = fq.scenarios.rig("pid").replace(controller=law, t_end=0.01)
    for check in (sc.validate, lambda: fq.simulate(sc)):
        with pytest.raises(fq.InvalidParameterError) as ei:
            check()
        assert ei.value.name == "controller" and "recorded by the sensors too" in str(ei.value)
    # The modal sweep engine refuses it as the dense one does.
    for engine in ("dense", "modal"):
        df = fq.sweep(sc, {"theta_d": [0.1]}, progress=False, engine=engine)
        assert list(df["status"]) == ["invalid"], engine
