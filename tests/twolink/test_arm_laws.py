"""Laws across both joints of the arm (``arm_controller``): a static
feedback and expressions over both links' signals. Each reads the joints'
measurements named ``{signal}_{joint}``, through each joint's sensors where
it has them, and its commands pass each joint's gain and chain."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError

NAMES = ("theta_1", "theta_dot_1", "tip_1", "theta_2", "theta_dot_2", "tip_2")
GAIN = ((-1.0, -0.8, -3.0, -0.1, -0.05, 0.5), (-0.05, -0.02, 0.4, -0.3, -0.2, -1.0))


def arm(t_end: float = 2.0) -> fq.TwoLinkScenario:
    """The preset without its joints' laws, recording every step (the
    control period is the step: a row is a control instant)."""
    return fq.scenarios.two_link("none").replace(t_end=t_end, stride=1)


def term(name: str) -> str:
    """An input as the feedback reads it: an angle as its error."""
    angle = name.startswith("theta_") and "dot" not in name
    return f"(theta_{name[-1]} - theta_d_{name[-1]})" if angle else name


def test_the_feedback_written_as_expressions_runs_the_same_arm():
    # The same arithmetic in the same order (sum_j g_ij e_j from the left):
    # the two runs agree bitwise, through both joints' quantizers and dead
    # zones.
    fb = arm().replace(arm_controller=fq.ArmFeedback(inputs=NAMES, gain=GAIN))
    rows = [
        " + ".join(f"({g!r})*{term(n)}" for g, n in zip(row, NAMES, strict=True)) for row in GAIN
    ]
    ex = arm().replace(arm_controller=fq.ArmExpression(command_1=rows[0], command_2=rows[1]))
    a, b = fb.simulate(), ex.simulate()
    assert abs(a.theta_1[-1] - a.theta_1[0]) > 0.05  # the law moved the arm
    for s in ("theta_1", "theta_2", "tip_1", "tip_2", "u_d_1", "u_d_2", "tau_1", "tau_2"):
        assert np.array_equal(a.series(s), b.series(s)), s


def test_each_command_reads_both_links_and_the_states_integrate():
    # Joint 1's command reads link 2's tip and joint 2's link 1's: at each
    # control instant the recorded command (before the chain, after the
    # joint's command_gain of 1) is the expression of the recorded signals,
    # to rounding. The state z integrates joint 2's error by the
    # exponential Euler step, here z + ts e (its rate does not read z).
    law = fq.ArmExpression(
        command_1="-1.4*e_1 - 1.3*theta_dot_1 - kc*tip_2",
        command_2="-0.3*e_2 - 0.28*theta_dot_2 + kc*tip_dot_1 - ki*z",
        params={"kc": 5.0, "ki": 0.5},
        defs={"e_1": "theta_1 - theta_d_1", "e_2": "theta_2 - theta_d_2"},
        states={"z": ("e_2", 0.0)},
    )
    sc = arm().replace(arm_controller=law)
    res = sc.simulate()
    d1, d2 = (j.theta_d for j in sc.joints)
    e1, e2 = res.theta_1 - d1, res.theta_2 - d2
    u1 = -1.4 * e1 - 1.3 * res.theta_dot_1 - 5.0 * res.tip_2
    u2 = -0.3 * e2 - 0.28 * res.theta_dot_2 + 5.0 * res.tip_dot_1 - 0.5 * res.z
    scale = np.max(np.abs(u1)) + np.max(np.abs(u2))
    assert np.max(np.abs(res.u_d_1 - u1)) < 1e-12 * scale
    assert np.max(np.abs(res.u_d_2 - u2)) < 1e-12 * scale
    # the cross terms count
    assert min(np.max(np.abs(5.0 * res.tip_2)), np.max(np.abs(5.0 * res.tip_dot_1))) > 1e-2 * scale
    ts = sc.ts
    z = np.concatenate([[0.0], np.cumsum(ts * e2)[:-1]])
    assert np.max(np.abs(res.z - z)) < 1e-12 * np.max(np.abs(z))
    assert "z" in res.to_pandas().columns


def test_a_sweep_varies_the_laws_params():
    law = fq.ArmExpression(
        command_1="-kp*(theta_1 - theta_d_1) - 1.5*theta_dot_1",
        command_2="-kp*(theta_2 - theta_d_2) - 0.2*theta_dot_2",
        params={"kp": 1.0},
    )
    sc = arm(1.0).replace(stride=10, arm_controller=law)
    df = fq.sweep(sc, {"arm_controller.params.kp": [0.5, 2.0]}, progress=False)
    assert list(df["status"]) == ["ok", "ok"]
    one = sc.set("arm_controller.params.kp", 2.0).simulate()
    ref = fq.metrics.step_metrics(one.t, one.theta_1, one.tip_1, sc.joints[0].theta_d)
    assert df["overshoot_pct_1"][1] == ref["overshoot_pct"]
    # The scenario and its law survive their table.
    assert fq.TwoLinkScenario.from_dict(sc.to_dict()) == sc


def test_with_sensors_an_arm_law_reads_what_they_give():
    # The rig's encoder and gauge at joint 1 only: the law's command is the
    # gain times the encoder's count (recorded as theta_measured_1); of
    # joint 1 a signal the sensors do not give is refused naming the
    # expression, of joint 2 (no sensors, the exact state) every signal is
    # read.
    gauge = fq.EncoderGauge(gauge_noise=0.01, seed=3)
    law = fq.ArmFeedback(inputs=("theta_1",), gain=((-1.0,), (0.0,)))
    sc = arm(0.5).replace(elbow_inertia=5e-3, arm_controller=law).set("joints.1.sensors", gauge)
    res = sc.simulate()
    want = -(res.theta_measured_1 - sc.joints[0].theta_d)
    assert np.array_equal(res.u_d_1, want)
    assert not np.array_equal(res.theta_measured_1, res.theta_1)
    bad = fq.ArmExpression(command_2="-tip_slope_1 - tip_slope_2")
    with pytest.raises(InvalidParameterError) as e:
        sc.replace(arm_controller=bad).validate()
    assert e.value.name == "arm_controller.command_2"
    assert "`tip_slope_1`" in str(e.value) and "tip_dot_1" in str(e.value)
    sc.replace(arm_controller=fq.ArmExpression(command_2="-tip_slope_2")).validate()
    bad = fq.ArmFeedback(inputs=("theta_1", "root_shear_1"), gain=((0.0, 1.0), (0.0, 0.0)))
    with pytest.raises(InvalidParameterError) as e:
        sc.replace(arm_controller=bad).validate()
    assert e.value.name == "arm_controller.inputs.2"


@pytest.mark.parametrize(
    ("kwargs", "name", "words"),
    [
        ({"command_2": "theta_2 +* 1"}, "arm_controller.command_2", "column 10"),
        ({"command_1": "theta_3"}, "arm_controller.command_1", "tip_dot_2"),
        ({"command_1": "theta"}, "arm_controller.command_1", "unknown name `theta`"),
        ({"states": {"theta_1": ("0", 0.0)}}, "arm_controller.states.theta_1", "already"),
        ({"params": {"kp": float("nan")}}, "arm_controller.params.kp", "finite"),
    ],  # fmt: skip
)
def test_a_bad_law_is_refused_where_it_is_written(kwargs, name, words):
    with pytest.raises(InvalidParameterError) as e:
        fq.ArmExpression(**kwargs)
    assert e.value.name == name
    assert words in str(e.value)


@pytest.mark.parametrize("name", ["energy", "z_2", "u_d_1"])
def test_a_state_named_as_the_arms_result_is_refused_before_the_run(name):
    law = fq.ArmExpression(states={name: ("0", 0.0)})
    with pytest.raises(InvalidParameterError) as e:
        arm().replace(arm_controller=law).validate()
    assert e.value.name == "arm_controller"
    assert f"`{name}`" in str(e.value)


def test_the_slot_names_its_kinds():
    with pytest.raises(TypeError, match="ArmFeedback, ArmLinear, ArmExpression"):
        fq.ArmController()
    with pytest.raises(InvalidParameterError) as e:
        arm().replace(arm_controller={"kind": "lqr"})
    assert e.value.name == "arm_controller.kind"
    # A table without a kind, the layout before the slot had kinds: a feedback.
    old = arm().replace(arm_controller={"inputs": ["theta_1"], "gain": [[-1.0], [0.0]]})
    assert isinstance(old.arm_controller, fq.ArmFeedback)
    assert fq.ARM_READS[:2] == ("theta_1", "theta_dot_1") and len(fq.ARM_READS) == 2 * len(
        fq.MEASURED
    )


def test_a_linear_law_across_the_joints_is_its_expression_law():
    # A PD at joint 1 and a PI at joint 2 whose integral also feeds joint 1,
    # as a linear law (the state stepped exactly under zero-order hold:
    # x + ts e, A = 0) and as expressions (the exponential Euler step, the
    # same x + ts e): the same arm to rounding (measured 5e-15 to 1.4e-13
    # of the motion; the actuators ideal so that no quantizer level flips on a
    # rounding). The state is recorded as x_1.
    sc = arm(2.0)
    sc = sc.replace(joints=tuple(j.replace(quantizer=None, dead_zone=None) for j in sc.joints))
    names = ("theta_1", "theta_d_1", "theta_dot_1", "theta_2", "theta_d_2", "theta_dot_2")
    linear = fq.ArmLinear(
        inputs=names,
        a=((0.0,),),
        b=((0.0, 0.0, 0.0, 1.0, -1.0, 0.0),),
        c=((-0.05,), (-0.1,)),
        d=((-1.4, 1.4, -1.3, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, -0.3, 0.3, -0.28)),
    )
    expr = fq.ArmExpression(
        command_1="-1.4*(theta_1 - theta_d_1) - 1.3*theta_dot_1 - 0.05*z",
        command_2="-0.3*(theta_2 - theta_d_2) - 0.28*theta_dot_2 - 0.1*z",
        states={"z": ("theta_2 - theta_d_2", 0.0)},
    )
    a, b = sc.replace(arm_controller=linear).simulate(), sc.replace(arm_controller=expr).simulate()
    assert np.max(np.abs(a.x_1)) > 0.1  # the integral matters
    assert np.max(np.abs(a.x_1 - b.z)) < 1e-12 * np.max(np.abs(b.z))
    for s in ("theta_1", "theta_2", "tip_1", "tip_2"):
        scale = np.max(np.abs(b.series(s)))
        assert np.max(np.abs(a.series(s) - b.series(s))) < 1e-12 * scale, s
    with pytest.raises(InvalidParameterError) as e:
        fq.ArmLinear(inputs=("theta_3",), d=((1.0,), (0.0,))).validate()
    assert e.value.name == "arm_controller.inputs.1" and "theta_d_2" in str(e.value)
    with pytest.raises(InvalidParameterError) as e:
        sc.replace(arm_controller=linear.replace(period=2e-3)).validate()
    assert e.value.name == "arm_controller.period"
