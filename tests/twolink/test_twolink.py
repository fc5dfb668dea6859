"""The two-link arm against what is known of it: its energy, the published
frequencies of its source, the exact frequencies of a clamped beam with a
tip body, and its linearisation against its own free vibration."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest
from flexquant.errors import InvalidParameterError
from scipy.optimize import brentq


def deluca(**changes) -> fq.TwoLinkScenario:
    """The preset's arm, uncontrolled, ideal actuators (undamped, as its
    source)."""
    arm = fq.scenarios.two_link("none")
    joints = tuple(j.replace(quantizer=None, dead_zone=None) for j in arm.joints)
    return arm.replace(joints=joints, **changes)


def bent(arm: fq.TwoLinkScenario, amps, thetas=(0.0, 0.0), rates=(0.0, 0.0)):
    """Both links bent as a * (z / L)^2, the joints at ``thetas``, ``rates``."""
    joints = []
    for j, a, th, w in zip(arm.joints, amps, thetas, rates, strict=True):
        shape = (0.0, 0.0, a / j.link.L**2)
        joints.append(j.replace(initial=fq.PolynomialState(alpha=shape, theta=th, theta_dot=w)))
    return arm.replace(joints=tuple(joints))


def test_energy_is_kept_over_ten_seconds_at_second_order():
    # Undamped, unforced, both links bent and both joints turning: the
    # implicit midpoint rule keeps the energy to O(dt^2) without drift.
    arm = bent(deluca(n_nodes=6, t_end=10.0, stride=1), (0.02, -0.01), (0.0, 0.8), (0.5, -0.3))
    errors = []
    for dt in (2e-3, 1e-3):
        res = arm.simulate(dt=dt, ts=dt)
        e = np.abs(res.energy - res.energy[0]) / res.energy[0]
        half = len(e) // 2
        # No drift: the second five seconds stray no further than the first.
        assert e[half:].max() <= e[:half].max(), dt
        errors.append(e.max())
    order = np.log2(errors[0] / errors[1])
    # Measured: 1.30e-6 and 3.27e-7 of E(0) (order 1.99; 8.2e-8 at 5e-4 s,
    # order 2.00), the largest in the first half.
    assert errors[1] < 1e-6, errors
    assert abs(order - 2.0) < 0.2, (errors, order)


def test_the_sources_frequencies_are_reproduced():
    # De Luca and Siciliano list 2.18 and 15.91 Hz for link 2 (a clamped
    # beam with the payload at its tip) and 0.48 and 1.80 Hz for link 1
    # (clamped, with the elbow, link 2 and the payload as a tip body), at
    # the straight arm. The model gives them in those two limits: link 1
    # made rigid, and link 2 shrunk to a stub whose loads sit at link 1's
    # tip. The tolerance is the source's rounding (half a unit of its last
    # digit).
    arm = deluca(n_nodes=16)
    link = arm.joints[0].link
    rigid = link.replace(EI=link.EI * 1e6)
    stiff1 = arm.replace(joints=(arm.joints[0].replace(link=rigid), arm.joints[1]))
    f = stiff1.frequencies(0.0, locked=True) / (2 * np.pi)
    assert f[:2] == pytest.approx([2.18, 15.91], abs=0.005)
    stub = link.replace(L=0.02, rho=1e-6, I=0.1)
    tip_mass = arm.elbow_mass + link.rho * link.L + arm.payload_mass
    tip_inertia = arm.payload_inertia + link.rho * link.L**3 / 3 + arm.payload_mass * link.L**2
    reduced = arm.replace(
        joints=(arm.joints[0], arm.joints[1].replace(link=stub)),
        elbow_mass=tip_mass,
        elbow_inertia=tip_inertia,
        payload_mass=0.0,
        payload_inertia=0.0,
    )
    f = reduced.frequencies(0.0, locked=True) / (2 * np.pi)
    assert f[:2] == pytest.approx([0.48, 1.80], abs=0.005)


def clamped_with_tip_body(ei, rho, length, mass, inertia, count):
    """Exact angular frequencies of a clamped beam with a tip mass and tip
    rotary inertia: w = A (cosh bx - cos bx) + B (sinh bx - sin bx), with
    EI w''(L) = omega^2 J w'(L) and EI w'''(L) = -omega^2 M w(L) (the
    natural conditions of the Lagrangian with the tip body), rho omega^2 =
    EI b^4: the roots of the 2x2 determinant in b."""

    def det(b):
        x = b * length
        ch, sh, c, s = np.cosh(x), np.sinh(x), np.cos(x), np.sin(x)
        om2 = ei * b**4 / rho
        # Columns A, B: w, w', w'', w''' at L.
        w = (ch - c, sh - s)
        wp = (b * (sh + s), b * (ch - c))
        wpp = (b**2 * (ch + c), b**2 * (sh + s))
        wppp = (b**3 * (sh - s), b**3 * (ch + c))
        r1 = [ei * wpp[k] - om2 * inertia * wp[k] for k in range(2)]
        r2 = [ei * wppp[k] + om2 * mass * w[k] for k in range(2)]
        return (r1[0] * r2[1] - r1[1] * r2[0]) / np.cosh(x) ** 2

    grid = np.linspace(0.05, 20.0, 8000) / length
    values = [det(b) for b in grid]
    roots = []
    for a, b, fa, fb in zip(grid, grid[1:], values, values[1:], strict=False):
        if fa * fb < 0:
            roots.append(brentq(det, a, b, xtol=1e-14))
        if len(roots) == count:
            break
    return np.array([np.sqrt(ei / rho) * b**2 for b in roots])


def test_a_vanishing_second_link_is_a_clamped_beam_with_a_tip_body():
    # The reduction: link 2 shrunk to a 2 cm stub of negligible mass, the
    # elbow and payload replaced by one tip body of mass M and inertia J on
    # link 1 (joint 2 locked, so hub 2 turns with link 1's tip). Its locked
    # frequencies are the clamped beam's with that tip body, solved exactly.
    # On 16 Hermite elements (measured) the first two agree to 2.4e-8 and
    # 5.8e-9 with a 4 cm stub and to 1.1e-8 and 2.4e-9 with 2 cm; the third
    # (203 rad/s) to 5.3e-6, the grid's own error, whatever the stub.
    arm = deluca(n_nodes=16)
    link = arm.joints[0].link
    mass, housing = 0.6, 0.01
    gaps = []
    for length in (0.04, 0.02):
        stub = link.replace(L=length, rho=1e-6, I=0.02)
        reduced = arm.replace(
            joints=(arm.joints[0], arm.joints[1].replace(link=stub)),
            elbow_mass=mass,
            elbow_inertia=housing,
            payload_mass=0.0,
            payload_inertia=0.0,
        )
        got = reduced.frequencies(0.0, locked=True)[:3]
        want = clamped_with_tip_body(link.EI, link.rho, link.L, mass, housing + 0.02, 3)
        gaps.append(np.max(np.abs(got - want) / want))
    assert max(gaps) < 1e-5, gaps


def spectrum_peak(t, x, near, width=0.05):
    """The frequency [Hz] of the largest peak of x within near*(1 +- width):
    Hann window, zero padding, parabolic interpolation on the log magnitude."""
    n = len(x)
    pad = 16 * n
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), pad))
    freqs = np.fft.rfftfreq(pad, t[1] - t[0])
    band = np.flatnonzero(np.abs(freqs - near) <= width * near)
    k = band[np.argmax(spec[band])]
    a, b, c = np.log(spec[k - 1 : k + 2])
    return freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])


@pytest.mark.parametrize("elbow", [0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4])
def test_the_linearisation_has_the_free_vibrations_frequencies(elbow):
    # Joints free, small bends, from rest: the tips ring at the linearised
    # arm's nonzero frequencies about the elbow angle, which change with it
    # (the second by -5% from 0 to 90 deg). The simulation and the
    # linearisation share the grid, so they differ by the spectrum's
    # resolution and the step's phase error: measured 6.5e-6 to 3.4e-5 at
    # the four angles; the first mode moves by 0.08% from 0 to 90 deg.
    arm = bent(deluca(n_nodes=8, dt=1e-3, ts=1e-3, t_end=40.0, stride=1), (1e-4, -1e-4), (0, elbow))
    res = arm.simulate()
    linear = arm.frequencies(elbow, locked=False) / (2 * np.pi)
    assert linear[:2] == pytest.approx([0.0, 0.0], abs=1e-6)
    for f in linear[2:4]:
        got = spectrum_peak(res.t, res.tip_1 + res.tip_2, f)
        assert got == pytest.approx(f, rel=2e-4), (elbow, f, got)


def test_the_frequencies_change_with_the_elbow_angle():
    arm = deluca(n_nodes=8)
    f0 = arm.frequencies(0.0) / (2 * np.pi)
    f90 = arm.frequencies(np.pi / 2) / (2 * np.pi)
    # Locked joints: the first mode stiffens by 9%, the second softens by 14%.
    assert f90[0] / f0[0] == pytest.approx(1.091, abs=0.005)
    assert f90[1] / f0[1] == pytest.approx(0.857, abs=0.005)
    # Symmetric in the elbow angle: M depends on it through cos, and the
    # sin terms vanish with the deflections.
    assert arm.frequencies(-1.0) == pytest.approx(arm.frequencies(1.0), rel=1e-12)


def test_each_joints_law_reads_its_own_joint():
    # A PD on joint 1 alone brings joint 1 to its target; joint 2, free,
    # only swings with the reaction.
    arm = fq.scenarios.two_link("pid")
    j1, j2 = arm.joints
    arm = arm.replace(joints=(j1, j2.replace(controller=fq.NoControl(), theta_d=1.0)), t_end=15.0)
    res = arm.simulate()
    assert res.theta_1[-1] == pytest.approx(j1.theta_d, abs=np.deg2rad(1.0))
    assert "integral_1" in res.values and "integral_2" not in res.values


def test_the_proposed_law_records_each_joints_estimates():
    res = fq.scenarios.two_link("proposed").simulate(t_end=0.05)
    for name in ("u_a", "e1_hat", "I_hat", "r_hat", "T_hat"):
        assert res.series(f"{name}_1").shape == res.t.shape
        assert res.series(f"{name}_2").shape == res.t.shape
    assert res.units()["theta_2"] == "rad"


def test_bad_input_names_the_parameter():
    arm = fq.scenarios.two_link("pid")
    cases = [
        (lambda: arm.set("joints.2.link.L", 0.0).validate(), "joints.2.link.L"),
        (lambda: arm.set("joints.1.link.EI", -1.0).validate(), "joints.1.link.EI"),
        (lambda: arm.replace(elbow_mass=-1.0).validate(), "elbow_mass"),
        (lambda: arm.replace(payload_inertia=float("nan")).validate(), "payload_inertia"),
        (lambda: arm.replace(ts=1.5e-3).validate(), "ts"),
        (lambda: arm.replace(n_nodes=1).validate(), "n_nodes"),
        (lambda: arm.replace(joints=(arm.joints[0],)), "joints"),
        (lambda: arm.set("joints.3.theta_d", 0.1), "joints.3.theta_d"),
        (lambda: arm.set("joints.1.controller.kp", -2.0).validate(), "joints.1.controller.kp"),
        (lambda: arm.set("joints.2.chain", ("drive", "quantizer")).validate(), "joints.2.chain.1"),
        (lambda: arm.frequencies(float("nan")), "theta_2"),
    ]
    for call, name in cases:
        with pytest.raises(InvalidParameterError) as e:
            call()
        assert e.value.name == name, (name, str(e.value))


def test_a_diverging_arm_keeps_its_record():
    # Without the housing's inertia, joint 2's reaction whips link 1's tip
    # (a mode near 1e4 rad/s) and the sampled law drives it unstable: the
    # error says when, and the record until then travels with it.
    arm = fq.scenarios.two_link("pid").replace(elbow_inertia=0.0)
    with pytest.raises(fq.errors.DivergedError) as e:
        arm.simulate(t_end=1.0)
    partial = e.value.partial
    assert isinstance(partial, fq.TwoLinkResult) and not partial.success
    assert len(partial.t) >= 1


def test_the_file_layout_round_trips():
    arm = fq.scenarios.two_link("proposed")
    again = fq.TwoLinkScenario.from_dict(arm.to_dict())
    assert again == arm
    assert again.joints[1].controller == arm.joints[1].controller


def test_the_linear_model_follows_the_arm_for_small_motions():
    # A small torque on joint 1 from rest, the elbow at 30 deg: the full
    # linear model (scipy's lsim of arm.lti) against the arm itself.
    # Measured: 6.2e-6 of theta_1's motion and 3.7e-5 of tip_1's, the size
    # of the 1 ms step's phase error on the 2.6 Hz mode ((w h)^2 / 12 =
    # 2e-5); the quadratic terms are smaller still at this motion.
    from scipy import signal

    elbow = np.radians(30.0)
    tau = 1e-3
    joints = tuple(j.replace(initial=fq.PolynomialState(alpha=(), theta=th))
                   for j, th in zip(deluca().joints, (0.0, elbow), strict=True))  # fmt: skip
    arm = deluca(t_end=1.0, stride=1).replace(joints=joints)
    arm = arm.set("joints.1.controller", {"kind": "open_loop", "torque": tau})
    res = arm.simulate()
    lin = arm.lti(theta_2=elbow).select(inputs=["u_1"], outputs=["theta_1", "tip_1"])
    _, y, _ = signal.lsim(lin.to_scipy(), np.full_like(res.t, tau), res.t)
    for k, name in enumerate(("theta_1", "tip_1")):
        got = res.series(name)
        gap = np.max(np.abs(got - y[:, k])) / np.max(np.abs(got))
        assert gap < 2e-4, (name, gap)


def test_an_lqr_for_the_pair():
    # The design a user makes: the arm's linearisation at the target elbow
    # angle, truncated to the rigid motions and two flexible modes, whose
    # eight outputs (angles, tips and their rates) are its state in other
    # coordinates; an LQR there (python-control), mapped onto the outputs,
    # run as an ArmFeedback on the full arm through both chains.
    control = pytest.importorskip("control")
    arm = fq.scenarios.two_link("none")
    elbow = arm.joints[1].theta_d
    names = ["theta_1", "theta_dot_1", "tip_1", "tip_dot_1",
             "theta_2", "theta_dot_2", "tip_2", "tip_dot_2"]  # fmt: skip
    reduced = arm.lti(theta_2=elbow, modes=2).select(outputs=names)
    c = reduced.c
    w = np.diag([1.0, 0.0, 100.0, 0.0, 1.0, 0.0, 100.0, 0.0])
    q = c.T @ w @ c
    q = 0.5 * (q + q.T) + 1e-6 * np.eye(len(q))
    k, _, poles = control.lqr(reduced.to_control(), q, np.eye(2))
    assert np.all(poles.real < 0)
    gain = -k @ np.linalg.inv(c)
    # On the full linear model the dropped modes, undamped as the source has
    # them, stay at the stability boundary: the largest real part is
    # +6.9e-5 1/s (spillover; a time constant of four hours).
    full = arm.lti(theta_2=elbow).select(outputs=names)
    closed = full.a + full.b @ gain @ full.c
    assert np.max(np.linalg.eigvals(closed).real) < 1e-4
    lqr = arm.replace(arm_controller=fq.ArmFeedback(inputs=tuple(names), gain=gain.tolist()))
    res = lqr.simulate()
    pd = fq.scenarios.two_link("pid").simulate()
    late = res.t >= 8.0
    # Measured: the final errors -1.65 and -1.13 deg (the dead zones; the PD
    # +0.10 and -2.79), link 2's tip over the last 2 s 0.53 mm (the PD 1.15).
    for j in (1, 2):
        err = res.series(f"theta_{j}")[-1] - arm.joints[j - 1].theta_d
        assert abs(err) < np.radians(2.0), (j, np.degrees(err))
    assert np.max(np.abs(res.tip_2[late])) < 0.6 * np.max(np.abs(pd.tip_2[late]))


def test_a_law_across_the_joints_needs_the_joints_free_of_their_own():
    arm = fq.scenarios.two_link("pid")
    law = fq.ArmFeedback(inputs=("theta_1",), gain=((-1.0,), (0.0,)))
    with pytest.raises(InvalidParameterError) as e:
        arm.replace(arm_controller=law).validate()
    assert e.value.name == "joints.1.controller"
    with pytest.raises(InvalidParameterError) as e:
        fq.ArmFeedback(inputs=("theta_3",), gain=((1.0,), (0.0,))).validate()
    assert e.value.name.startswith("arm_controller.inputs")
    with pytest.raises(InvalidParameterError) as e:
        fq.ArmFeedback(inputs=("theta_1",), gain=((1.0,),)).validate()
    assert e.value.name == "arm_controller.gain"


def test_what_a_run_refuses_validate_refuses():
    # validate() builds what a run builds: the chain, the load, the grid.
    arm = fq.scenarios.two_link("pid")
    short = fq.SeparableDisturbance(profile=(1.0, 1.0), series=(1.0,) * 20000, dt=1e-3)
    uncovered = fq.SeparableDisturbance(profile=1.0, series=(1.0, 1.0), dt=1e-3)
    cases = [
        (arm.replace(n_nodes=3), "n_nodes"),
        (arm.set("joints.1.disturbance", short), "joints.1.disturbance.profile"),
        (arm.set("joints.2.disturbance", uncovered), "joints.2.disturbance.series"),
        (arm.set("joints.2.chain", ("quantizer", "drive")), "joints.2.chain"),
        (arm.replace(max_output_bytes=1000), None),
    ]
    for sc, name in cases:
        with pytest.raises(fq.FlexquantError) as e:
            sc.validate()
        if name is not None:
            assert getattr(e.value, "name", "").startswith(name), (name, str(e.value))


def test_nodal_fields_given_as_functions_are_evaluated_on_each_links_grid():
    arm = deluca(t_end=0.01)
    shape = fq.NodalState(alpha=lambda z: 1e-3 * (z / z[-1]) ** 2)
    arm = arm.set("joints.2.initial", shape)
    res = arm.simulate()
    assert res.tip_2[0] == pytest.approx(1e-3, rel=1e-12)


def test_an_arm_controller_given_as_a_table_is_a_component():
    arm = fq.scenarios.two_link("none")
    law = {"kind": "feedback", "inputs": ["theta_1"], "gain": [[-1.0], [0.0]]}
    arm = arm.replace(arm_controller=law)
    assert isinstance(arm.arm_controller, fq.ArmFeedback)
    assert hash(arm) == hash(arm)
    again = arm.set("arm_controller.gain.1.1", -2.0)
    assert again.arm_controller.gain[0][0] == -2.0


def test_a_joint_validates_what_is_inside_it():
    with pytest.raises(InvalidParameterError) as e:
        fq.Joint(controller=fq.PIDController(kp=-1.0)).validate()
    assert e.value.name == "joint.controller.kp"


def test_sensors_at_the_joints():
    # The rig's encoder and gauge at both joints, each with its own noise:
    # the laws read the counts (a whole number of 2 pi / 4096 steps within
    # one step of the angle), the readings are recorded per joint, and a
    # seed gives the same run. The elbow housing is 5e-3 kg m^2 here: with
    # the preset's 4.5e-4, joint 2's PD through the 50 Hz rate filter drives
    # the housing's mode unstable within 0.21 s (measured).
    gauge = fq.EncoderGauge(gauge_noise=0.01, seed=3)
    arm = fq.scenarios.two_link("pid").replace(elbow_inertia=5e-3, t_end=1.0)
    arm = arm.set("joints.1.sensors", gauge).set("joints.2.sensors", gauge.replace(seed=4))
    res = arm.simulate()
    step = 2 * np.pi / 4096
    for j in (1, 2):
        counts = res.series(f"theta_measured_{j}") / step
        assert np.max(np.abs(counts - np.round(counts))) < 1e-9
        assert np.max(np.abs(res.series(f"theta_measured_{j}") - res.series(f"theta_{j}"))) <= step
    again = arm.simulate()
    assert np.array_equal(res.tip_measured_2, again.tip_measured_2)
    other = arm.set("joints.2.sensors.seed", 5).simulate()
    assert not np.array_equal(res.tip_measured_2, other.tip_measured_2)


def test_the_links_reduced_to_modes_converge_to_the_full_grid():
    # Each link's deflection on its first k modes (a Ritz reduction of the
    # same Lagrangian): every mode kept is a change of coordinates (the
    # same run to rounding), and fewer modes leave an error that falls by
    # about an order of magnitude per mode. Measured on the preset's PD
    # without quantizers and dead zones (whose switching would amplify any
    # difference), 3 s, largest gap over the largest value: theta_2 4.9e-4,
    # 9.1e-6, 3.6e-8 and tip_2 2.7e-4, 1.25e-5, 1.1e-7 at k = 2, 4, 8;
    # 2e-13 at k = 16. The bounds are these times 3.
    arm = fq.scenarios.two_link("pid").replace(t_end=3.0, stride=1)
    joints = tuple(j.replace(quantizer=None, dead_zone=None) for j in arm.joints)
    arm = arm.replace(joints=joints)
    full = arm.simulate()
    bounds = {16: 1e-12, 8: (1.1e-7, 3.3e-7), 4: (2.7e-5, 3.8e-5), 2: (1.5e-3, 8.1e-4)}
    for k, bound in bounds.items():
        res = arm.replace(modes=k).simulate()
        gaps = [
            np.max(np.abs(res.series(s) - full.series(s))) / np.max(np.abs(full.series(s)))
            for s in ("theta_2", "tip_2")
        ]
        limits = (bound, bound) if isinstance(bound, float) else bound
        assert all(g < lim for g, lim in zip(gaps, limits, strict=True)), (k, gaps)
    with pytest.raises(InvalidParameterError) as e:
        arm.replace(modes=2 * arm.n_nodes + 1).validate()
    assert e.value.name == "modes" and "1..=16" in str(e.value)


def test_fq_lti_linearises_the_arm_about_an_elbow_angle():
    arm = fq.scenarios.two_link("pid")
    a, b = fq.lti(arm, theta_2=0.5, modes=2), arm.lti(0.5, 2)
    assert np.array_equal(a.a, b.a) and a.outputs == b.outputs
    for kwargs, name in (({}, "theta_2"), ({"theta_2": 0.5, "outputs": ["tip"]}, "outputs")):
        with pytest.raises(InvalidParameterError) as e:
            fq.lti(arm, **kwargs)
        assert e.value.name == name
    with pytest.raises(InvalidParameterError) as e:
        fq.lti(fq.scenarios.paper("pid"), theta_2=0.5)
    assert e.value.name == "theta_2"


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("joints.2.controller.kp", "abc"),
        ("joints.2.theta_d", "x"),
        ("joints.1.link.EI", "q"),
        ("joints.2.controller.kind", "pidd"),
        ("joints.1.quantizer.eps", "a"),
    ],
)
def test_an_error_inside_a_joint_names_where_the_user_put_it(path, value):
    # By a dotted path, in a table and in a file: the joint's own component
    # names its field under its slot (controller.kp); the arm's error says
    # joints.2.controller.kp.
    arm = fq.scenarios.two_link("pid")
    with pytest.raises(InvalidParameterError) as e:
        arm.set(path, value)
    assert e.value.name == path
    table = arm.to_dict()
    *inner, last = path.split(".")[2:]
    node = table["joints"][int(path.split(".")[1]) - 1]
    for key in inner:
        node = node[key]
    node[last] = value
    with pytest.raises(InvalidParameterError) as e:
        fq.TwoLinkScenario.from_dict(table)
    assert e.value.name == path
    with pytest.raises(InvalidParameterError) as e:
        arm.replace(joints=table["joints"])
    assert e.value.name == path
