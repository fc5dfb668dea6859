"""A law written in Python at a joint of the arm: it reads its joint's
measurement as the single link's Python law reads the link's, its states
advance in the core, and what it cannot do is refused by name."""

from __future__ import annotations

import dataclasses
import threading

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError


def arm() -> fq.TwoLinkScenario:
    return fq.scenarios.two_link("pid").replace(t_end=1.0, stride=1)


def pid_in_python(c: fq.PIDController) -> fq.PythonController:
    """Joint 2's PID of the preset, its integral a state of the law."""
    return fq.PythonController(
        lambda m, x: -c.kp * (m.theta - m.theta_d) - c.kd * m.theta_dot - c.ki * x[0],
        rates=lambda m, x: [m.theta - m.theta_d],
        states={"e_int": 0.0},
    )


def test_a_python_law_at_a_joint_runs_as_the_built_in_law():
    # The preset's PID at joint 2 written in Python: the same products in
    # the same order, the integral stepped by the core's rule, so the same
    # arm bitwise; the state is recorded with the joint's suffix.
    sc = arm()
    c = sc.joints[1].controller
    assert isinstance(c, fq.PIDController)
    a = sc.simulate()
    b = sc.set("joints.2.controller", pid_in_python(c)).simulate()
    for s in ("theta_1", "theta_2", "tip_1", "tip_2", "u_d_2", "tau_2"):
        assert np.array_equal(a.series(s), b.series(s)), s
    e = b.theta_2 - sc.joints[1].theta_d
    want = np.concatenate([[0.0], np.cumsum(sc.ts * e)[:-1]])
    assert np.max(np.abs(b.e_int_2 - want)) <= 1e-12 * np.max(np.abs(want))


def test_the_profile_is_the_joints_own_link():
    seen: list[tuple[float, float, int]] = []

    def law(m: fq.Measurement) -> float:
        seen.append((m.alpha[-1], m.tip, len(m.alpha)))
        return 0.0

    sc = arm().replace(t_end=0.05)
    sc.set("joints.2.controller", fq.PythonController(law, profile=True)).simulate()
    assert len(seen) == 51
    assert all(a == tip and n == sc.n_nodes + 1 for a, tip, n in seen)
    assert max(abs(tip) for _, tip, _ in seen) > 0  # link 2 bends under joint 1's motion


def test_its_exception_reaches_the_caller():
    def law(m: fq.Measurement) -> float:
        if m.t > 0.02:
            raise ZeroDivisionError("the law's own")
        return 0.0

    with pytest.raises(ZeroDivisionError, match="the law's own") as e:
        arm().set("joints.1.controller", fq.PythonController(law)).simulate()
    # What was recorded before the stop travels with it: the instants up to
    # the last control instant the law answered.
    partial = e.value.partial  # type: ignore[attr-defined]
    assert isinstance(partial, fq.TwoLinkResult) and not partial.success
    assert partial.t[-1] == pytest.approx(0.02)


def test_what_a_python_law_at_a_joint_cannot_do_is_refused_by_name():
    law = fq.PythonController(lambda m: 0.0)
    free = arm().set("joints.1.controller", fq.NoControl())
    with_law = free.set("joints.2.controller", law).replace(
        arm_controller=fq.ArmFeedback(inputs=("theta_1",), gain=((-1.0,), (0.0,)))
    )
    with pytest.raises(InvalidParameterError) as e:
        with_law.simulate()
    assert e.value.name == "joints.2.controller"
    with pytest.raises(InvalidParameterError) as e:
        free.set("joints.2.controller", law).to_dict()
    assert "file" in str(e.value)
    state = fq.PythonController(lambda m, x: 0.0, rates=lambda m, x: [0.0], states={"z": 0.0})
    with pytest.raises(InvalidParameterError) as e:
        free.set("joints.2.controller", state).simulate()
    assert e.value.name == "joints.2.controller" and "z_2" in str(e.value)


def test_an_output_may_not_take_a_name_of_the_result():
    reserved = set(fq._core.two_link_reserved())
    public = {n for n in dir(fq.TwoLinkResult) if not n.startswith("_")}
    fields = {f.name for f in dataclasses.fields(fq.TwoLinkResult)}
    assert public | fields <= reserved


def test_a_sweep_runs_a_python_law_at_a_joint_as_the_built_in_one():
    # In this process and in two worker processes: the rows of the preset's
    # PID written in Python at joint 2 are the built-in sweep's, bitwise,
    # kept trajectories included; a law that cannot be shipped is named.
    sc = arm().replace(stride=10)
    space = {"joints.1.controller.kp": [0.5, 2.0], "elbow_mass": [0.8, 1.2]}
    builtin = fq.sweep(sc, space, progress=False, keep_trajectory=True)
    py = sc.set("joints.2.controller", pid_in_python(sc.joints[1].controller))
    for options in ({}, {"processes": 2}):
        rows = fq.sweep(py, space, progress=False, keep_trajectory=True, **options)
        assert list(rows["status"]) == ["ok"] * 4
        for col in builtin.columns:
            if col in ("t", "theta_1", "tip_1", "theta_2", "tip_2"):
                assert all(
                    np.array_equal(a, b) for a, b in zip(rows[col], builtin[col], strict=True)
                )
            elif builtin[col].dtype.kind == "f":
                assert np.array_equal(rows[col], builtin[col], equal_nan=True), (options, col)
    lock = threading.Lock()
    unshippable = fq.PythonController(lambda m: 0.0 if lock else 1.0)
    with pytest.raises(InvalidParameterError) as e:
        fq.sweep(sc.set("joints.2.controller", unshippable), space, progress=False, processes=2)
    assert e.value.name == "joints.2.controller.law"
