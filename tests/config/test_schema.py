"""The configuration schema: one definition in the core, typed mirrors in
Python. Wrong types are refused where the user wrote them, errors carry the
dotted path that ``Scenario.set`` and TOML accept, files of the earlier
layout still load, and the dict form round-trips."""

from __future__ import annotations

import math
import textwrap

import flexquant as fq
import numpy as np
import pytest
from flexquant import _core
from flexquant.errors import InvalidParameterError


def named(name: str, make):
    """``make()`` raises an InvalidParameterError naming ``name``, also in its text."""
    with pytest.raises(InvalidParameterError) as info:
        make()
    e = info.value
    assert e.name == name, (e.name, str(e))
    assert f"`{name}`" in str(e), str(e)
    assert isinstance(e, ValueError)
    return e


# ------------------------------------------------ wrong types, where written


@pytest.mark.parametrize(
    ("name", "make", "words"),
    [
        ("controller.kp", lambda: fq.PIDController(kp="abc"), "must be a number; must be >= 0"),
        ("plant.L", lambda: fq.PlantParams(L="0.4"), "must be a number"),
        ("plant.L", lambda: fq.PlantParams(L=True), "must be a number"),
        ("dead_zone.one_sided", lambda: fq.DeadZone(one_sided="false"), "true or false"),
        ("energy_balance", lambda: fq.Scenario(energy_balance="no"), "true or false"),
        ("store_profile", lambda: fq.Scenario(store_profile="false"), "true or false"),
        ("n_nodes", lambda: fq.Scenario(n_nodes=16.0), "an integer in [4, "),
        ("n_nodes", lambda: fq.Scenario(n_nodes=None), "an integer in [4, "),
        ("scheme", lambda: fq.Scenario(scheme="implicitt"), "implicit, explicit, exponential"),
        ("controller.mu.3", lambda: fq.ProposedController(mu=(1, 1, "x", 1, 1, 1, 1, 1)), "number"),
        ("controller.mu", lambda: fq.ProposedController(mu=(1.0,) * 7), "length"),
        ("controller", lambda: fq.Scenario().replace(controller=lambda m: 0.0), "PIDController"),
        ("quantizer", lambda: fq.Scenario(quantizer="hysteresis"), "HysteresisQuantizer"),
        ("initial", lambda: fq.Scenario(initial=None), "PolynomialState"),
        ("plant", lambda: fq.Scenario(plant=None), "PlantParams"),
        ("disturbance.amplitudes", lambda: fq.SineDisturbance(amplitudes=None), "list"),
        ("initial.theta", lambda: fq.InitialState(theta="x"), "number"),
    ],
)
def test_wrong_type_is_refused_naming_the_dotted_path(name, make, words):
    e = named(name, make)
    assert words in str(e)


@pytest.mark.parametrize(
    "dtype", [np.float16, np.float32, np.float64, np.int8, np.int32, np.int64, np.uint16]
)
def test_numpy_scalars_of_any_type_are_accepted_alike(dtype):
    x = dtype(2)
    assert fq.PIDController(kp=x).kp == 2.0
    assert fq.PlantParams(L=x).L == 2.0
    assert fq.Scenario(n_nodes=np.int64(8), stride=np.uint8(3)).stride == 3
    assert type(fq.PIDController(kp=x).kp) is float  # normalised, so configs compare equal
    assert fq.PIDController(kp=x) == fq.PIDController(kp=2.0)


def test_numpy_bool_is_a_bool_not_a_number():
    assert fq.Scenario(energy_balance=np.bool_(True)).energy_balance is True
    named("controller.kd", lambda: fq.PIDController(kd=np.bool_(True)))


# ------------------------------------------------ ranges: at validate() and at a run


def test_ranges_are_checked_by_validate_and_by_every_run():
    bad = fq.PIDController(kp=-1.0)  # a type-correct value builds
    named("controller.kp", bad.validate)
    named("controller.kp", lambda: fq.simulate(t_end=0.01, controller=bad))
    assert fq.PIDController(kp=1.0).validate() == fq.PIDController(kp=1.0)


def test_scenario_validate_checks_what_a_run_checks_without_running():
    sc = fq.scenarios.paper("pid")
    assert sc.validate() is sc
    named("ts", lambda: sc.replace(ts=3e-3).validate())  # not a multiple of dt = 2 ms
    nodal = fq.NodalState(alpha=lambda z: 0.5 * z[1:] ** 2)  # one value short
    named("initial.alpha", lambda: sc.replace(initial=nodal).validate())
    named("controller.kp", lambda: sc.set("controller.kp", -1.0).validate())
    short = fq.OpenLoop(torque=(0.1,) * 3, dt=1e-3)
    named("controller.torque", lambda: sc.replace(controller=short).validate())
    law = fq.PythonController(lambda m: 0.0)
    assert sc.replace(controller=law).validate().controller is law


def test_an_error_name_is_a_path_that_set_accepts():
    sc = fq.scenarios.paper("proposed").replace(t_end=0.01)
    bad = sc.set("controller.mu.3", -1.0)
    assert bad.controller.mu[2] == -1.0
    e = named("controller.mu.3", lambda: fq.simulate(bad))
    assert "must be > 0" in str(e)
    # The same path puts the value back, so the error's name is usable as it is.
    assert bad.set(e.name, 0.1) == sc
    # Nodal data: rows and elements 1-based.
    field = fq.FieldDisturbance(values=np.ones((11, 16)), dt=1e-3)
    e = named(
        "disturbance.values.1", lambda: fq.simulate(n_nodes=16, t_end=0.01, disturbance=field)
    )
    assert "n_nodes + 1 = 17" in str(e)


def test_nodal_field_of_the_wrong_shape_is_not_reshaped():
    # Was silently reshaped from (2, 34) to (4, 17).
    wide = fq.FieldDisturbance(values=np.ones((2, 34)), dt=1.0)
    named("disturbance.values.1", lambda: fq.simulate(n_nodes=16, t_end=0.5, disturbance=wide))


def test_unknown_keys_and_kinds_list_the_known_ones():
    e = named("plant.kind", lambda: fq.Scenario.from_dict({"plant": {"kind": "x", "L": 0.5}}))
    assert "EI" in str(e) and "rho" in str(e)
    e = named(
        "controller.kpp", lambda: fq.Scenario.from_dict({"controller": {"kind": "pid", "kpp": 1}})
    )
    assert "kp, ki, kd" in str(e)
    e = named("controller.kind", lambda: fq.Scenario.from_dict({"controller": {"kind": "lqr"}}))
    assert "proposed" in str(e) and "pid" in str(e)
    named("controller.kpp", lambda: fq.Scenario().set("controller.kpp", 1.0))
    # The core refuses the same on its own (a dict built by hand).
    e = named("controller.kpp", lambda: _core.check({"controller": {"kind": "pid", "kpp": 1}}))
    assert "known: kp, ki, kd" in str(e)
    named("dead_zone.kind", lambda: _core.check({"dead_zone": {"kind": "x"}}))


def test_kind_is_read_wherever_it_stands_in_a_table():
    d = {"controller": {"kp": 25.0, "kind": "pid"}}
    assert fq.Scenario.from_dict(d).controller == fq.PIDController(kp=25.0)
    assert _core.check(d)["controller"]["kp"] == 25.0


def test_setting_a_kind_gives_that_kinds_defaults():
    sc = fq.Scenario().set("controller.kind", "pid")
    assert sc.controller == fq.PIDController()
    named("controller.kind", lambda: fq.Scenario().set("controller.kind", "lqr"))
    sc = fq.Scenario().set("controller", {"kind": "adaptive", "k": 2.0})
    assert sc.controller == fq.AdaptiveController(k=2.0)


# ------------------------------------------------------------ dict and TOML form


@pytest.mark.parametrize("family", ["paper", "quanser"])
@pytest.mark.parametrize("method", fq.scenarios.METHODS)
def test_dict_and_toml_round_trip(tmp_path, family, method):
    sc = fq.scenarios.preset(family, method).replace(
        initial=fq.PolynomialState(alpha=(0.0, 0.0, 0.4, -0.1), theta=0.1),
        disturbance=fq.SeparableDisturbance(
            profile=tuple(np.linspace(0, 1, 17)), series=(1.0, 2.0), dt=5.0
        ),
    )
    assert fq.Scenario.from_dict(sc.to_dict()) == sc
    path = tmp_path / "s.toml"
    sc.save(path)
    assert fq.Scenario.load(path) == sc
    # The dict users write is the dict the core runs.
    assert fq.schema.plain(_core.check(sc.to_dict()), "") == fq.schema.plain(
        {**_core.check({}), **sc.to_core()}, ""
    )


def test_toml_of_the_earlier_layout_still_loads(tmp_path):
    # As the previous version wrote it: the initial state without a kind.
    old = textwrap.dedent(
        """
        n_nodes = 16
        dt = 0.002
        t_end = 10.0
        scheme = "exponential"
        discretization = "hermite"
        stride = 1
        theta_d = 0.2617993877991494
        energy_balance = false
        store_profile = true
        max_output_bytes = 2147483648
        name = "paper-pid"

        [plant]
        L = 0.419
        EI = 0.157
        T = 0.01
        I = 0.0038
        c = 0.02
        rho = 0.1

        [initial]
        alpha_poly = [0.0, 0.0, 0.5]
        alpha_dot_poly = []
        theta = 0.0
        theta_dot = 0.0

        [disturbance]
        kind = "sine_series"
        offset = 0.6
        amplitudes = [1.0, 1.0, 1.0]
        omega = 3.141592653589793
        scale = 0.01

        [controller]
        kind = "pid"
        kp = 20.0
        ki = 0.01
        kd = 5.0

        [quantizer]
        kind = "hysteresis"
        u_min = 0.02
        eps = 0.5

        [dead_zone]
        g = 1.0
        l1 = 0.2
        l2 = -0.2
        one_sided = false
        """
    )
    path = tmp_path / "old.toml"
    path.write_text(old)
    sc = fq.Scenario.load(path)
    assert sc == fq.scenarios.paper("pid")


def test_callables_are_evaluated_on_the_grid_and_refused_in_files(tmp_path):
    sc = fq.Scenario(n_nodes=8, t_end=0.0, initial=fq.NodalState(alpha=lambda z: 0.5 * z**2))
    z = fq.config.grid(8, sc.plant.L)
    np.testing.assert_array_equal(sc.to_core()["initial"]["alpha"], 0.5 * z**2)
    named("initial.alpha", lambda: sc.save(tmp_path / "x.toml"))
    const = fq.SeparableDisturbance(profile=2.0, series=(1.0, 1.0), dt=1.0)
    assert (
        fq.Scenario(n_nodes=8, disturbance=const).to_core()["disturbance"]["profile"] == [2.0] * 9
    )


def test_python_controller_is_not_written_to_a_file(tmp_path):
    sc = fq.Scenario(controller=fq.PythonController(lambda m: 0.0))
    named("controller", lambda: sc.save(tmp_path / "x.toml"))
    named("controller.law", lambda: fq.PythonController(law=3.0))
    named("controller.reset", lambda: fq.PythonController(lambda m: 0.0, reset=1))


# ------------------------------------------------------------- mirrors


def test_defaults_docs_and_ranges_come_from_the_core():
    # The Python classes declare no numbers: the defaults are the core's.
    entry = {(e["slot"], e["kind"]): e for e in _core.schema()}[("controller", "proposed")]
    assert fq.ProposedController().mu == tuple(entry["default"]["mu"])
    doc = fq.ProposedController.__doc__
    assert "Parameters" in doc and "mu\n" in doc and "> 0" in doc
    assert "[1e-12, " in fq.PlantParams.__doc__ and "(SI units), or 0" in fq.PlantParams.__doc__


def test_a_mirror_that_disagrees_with_the_core_is_refused_at_definition():
    with pytest.raises(TypeError, match="kp"):

        class BadPid(fq.config.Controller, kind="pid"):
            kp: float = fq.schema.CORE

    with pytest.raises(TypeError, match="no kind"):

        class Unknown(fq.config.Controller, kind="lqr"):
            pass


def test_nan_and_infinity_reach_the_rule_that_names_them():
    e = named("plant.EI", lambda: fq.simulate(plant=fq.PlantParams(EI=math.nan), t_end=0.01))
    assert "finite" in str(e)
    named("ts", lambda: fq.Scenario(ts=math.inf).validate())


def test_legacy_and_odd_tables_are_named_errors_or_read_as_before(tmp_path):
    # A legacy nodal table loads, and saves again (the empty rate is the
    # nodal form's empty list, not a function).
    sc = fq.Scenario.from_dict({"initial": {"alpha_nodes": [0.0] * 17}})
    assert sc.initial.alpha_dot == ()
    sc.save(tmp_path / "s.toml")
    assert fq.Scenario.load(tmp_path / "s.toml") == sc
    # set() reads a legacy table as from_dict does.
    legacy = fq.Scenario().set("initial", {"alpha_poly": [0.0, 0.0, 0.3]})
    assert legacy.initial == fq.PolynomialState(alpha=(0.0, 0.0, 0.3))
    named("initial.kind", lambda: fq.Scenario.from_dict({"initial": {"alpha": [0, 0, 1]}}))
    named(
        "initial.bogus", lambda: fq.Scenario.from_dict({"initial": {"alpha_poly": [], "bogus": 1}})
    )
    named("scenario", lambda: fq.Scenario.from_dict([1, 2]))  # type: ignore[arg-type]
    named("controller.kind", lambda: fq.Scenario.from_dict({"controller": {"kind": ["pid"]}}))
    named("controller.kind", lambda: fq.Scenario().set("controller.kind", ["pid"]))
    named("initial.alpha.\u00b2", lambda: fq.Scenario().set("initial.alpha.\u00b2", 1.0))


def test_an_absent_stage_can_be_set_by_path():
    assert fq.Scenario().set("quantizer.kind", "uniform").quantizer == fq.UniformQuantizer()
    assert fq.Scenario().set("dead_zone.g", 2.0).dead_zone == fq.DeadZone(g=2.0)
    named("quantizer.u_min", lambda: fq.Scenario().set("quantizer.u_min", 0.1))


def test_nodal_values_must_be_real_numbers():
    complex_alpha = fq.NodalState(alpha=lambda z: z * 1j)
    e = named("initial.alpha", lambda: fq.simulate(t_end=0.01, initial=complex_alpha))
    assert "real numbers" in str(e)
    assert type(fq.NodalState(alpha=np.float64(0.1)).alpha) is float


def test_a_slots_base_is_not_a_component_and_says_which_are():
    import pytest

    for base, kind in ((fq.Sensors, "EncoderGauge"), (fq.Controller, "PIDController")):
        with pytest.raises(TypeError, match=f"base of the .* kinds.*{kind}"):
            base()


def test_a_component_set_at_the_top_names_its_own_fields():
    # set_path on a component itself (not inside a scenario): the error names
    # the field under the component's slot, as its constructor does.
    from flexquant.schema import set_path

    with pytest.raises(InvalidParameterError) as e:
        set_path(fq.PIDController(), "kp", "abc")
    assert e.value.name == "controller.kp"
