"""The model of the paper's Section V rig (``scenarios.rig``) against what is
known of the rig (the Quanser SRV02 user manual, Quanser's set-up scripts
and a lab report of the link's free oscillation; the documentation's rig
page lists each fact with its source) and against exact solutions of
the model: the drive's stall torque and no-load speed, the rigid-body
voltage step, the link's free oscillation with the hub held, the limits of
every record, the sensors' resolution, the rate-loop limit behind the
preset's one change to the paper's gains, and the refusals of bad input."""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
import pytest
import scipy.linalg
from flexquant.errors import InvalidParameterError
from flexquant.sweeps import noise_seed

MOTOR = fq.MotorDrive()
#: Hub torque per armature ampere and the back-EMF constant at the hub.
C_AMP = MOTOR.eta_g * MOTOR.kg * MOTOR.eta_m * MOTOR.kt
K_BEMF = MOTOR.kg * MOTOR.km
TORQUE_PER_VOLT = C_AMP / MOTOR.rm
DAMPING = C_AMP * K_BEMF / MOTOR.rm + MOTOR.beq


def _open_loop(volts: float, **changes: object) -> fq.Scenario:
    """The rig's link and drive driven by a constant voltage, no sensors."""
    return fq.scenarios.rig("none").replace(
        controller=fq.OpenLoop(torque=volts),
        command_gain=1.0,
        quantizer=None,
        dead_zone=None,
        sensors=None,
        **changes,
    )


def test_drive_constants_are_the_rig_arithmetic() -> None:
    # docs/user_guide/rig.md: tau = 0.1284 V - (0.0690 + Beq) w, Beq = 0.015.
    assert TORQUE_PER_VOLT == pytest.approx(0.1284, abs=5e-5)
    assert DAMPING == pytest.approx(0.0690 + 0.015, abs=5e-5)
    assert fq.scenarios.rig("pid").command_gain == pytest.approx(1.0 / TORQUE_PER_VOLT, rel=1e-12)


def test_stall_torque_and_no_load_speed_at_10_volts() -> None:
    res = fq.simulate(_open_loop(10.0, t_end=10.0))
    # At rest the torque is the stall torque: 10 V / 2.6 ohm = 3.85 A, below 4 A.
    assert res.tau[0] == pytest.approx(10.0 * TORQUE_PER_VOLT, rel=1e-12)
    assert res.tau[0] == pytest.approx(1.284, abs=1e-3)
    # The motor alone turns at 10 V * 0.1284 / 0.0840 = 15.3 rad/s (docs/user_guide/rig.md).
    w_free = 10.0 * TORQUE_PER_VOLT / DAMPING
    assert w_free == pytest.approx(15.3, abs=0.05)
    # The rig's link is damped structurally (on its deflection only), so
    # nothing brakes a link turning rigidly: once the first mode excited by
    # the start has died out (its decay time 1 / (zeta omega) is 1.6 s) the
    # hub turns at the motor's no-load speed with no torque, and the link
    # is straight.
    assert res.theta_dot[-1] == pytest.approx(w_free, rel=1e-5)
    assert abs(res.tau[-1]) < 1e-5 * res.tau[0]
    assert abs(res.tip[-1]) < 1e-6


def test_a_full_command_reaches_the_dac_limit_and_the_stall_torque() -> None:
    """The rig's chain in its order: the quantizer (software) first, then the
    +-10 V DAC, then the amplifier's dead zone and the motor. A command far
    above 10 V is quantized to a level above 10 V and clipped to 10 V, so
    the motor gets the DAC's full range: 10 V - 0.1 V of dead zone = 9.9 V,
    1.271 N m at rest (about the 1.27 N m stall torque), and the hub runs up
    to 9.9 / 10 of the motor's 15.3 rad/s no-load speed (within 3% of it),
    with the link straight. In the paper's order (DAC limit, then quantizer)
    the same command reaches only the quantizer's level below 10 V."""
    sc = fq.scenarios.rig("none").replace(
        controller=fq.OpenLoop(torque=40.0), command_gain=1.0, sensors=None, t_end=10.0
    )
    assert sc.chain == ("quantizer", "saturation", "dead_zone", "drive")
    res = fq.simulate(sc)
    assert res.v[0] == 10.0
    assert res.tau[0] == pytest.approx(9.9 * TORQUE_PER_VOLT, rel=1e-12)
    assert res.tau[0] == pytest.approx(1.27, abs=0.005)
    w = 9.9 * TORQUE_PER_VOLT / DAMPING
    assert res.theta_dot[-1] == pytest.approx(w, rel=1e-5)
    assert res.theta_dot[-1] == pytest.approx(15.3, rel=0.03)
    assert abs(res.tip[-1]) < 1e-6
    # With the paper's damping on the absolute velocity, the same steady
    # rotation bends the link against its own drag, and brakes the hub.
    absolute = fq.simulate(sc.replace(plant=sc.plant.replace(damping="absolute")))
    assert abs(absolute.tip[-1]) > 5e-3
    assert absolute.theta_dot[-1] < 0.97 * w
    paper_order = fq.simulate(sc.replace(chain=("saturation", "quantizer", "dead_zone", "drive")))
    assert paper_order.v[0] < 7.0


def test_the_chain_and_the_damping_survive_a_file(tmp_path) -> None:
    sc = fq.scenarios.rig("pid")
    sc.save(tmp_path / "rig.toml")
    back = fq.Scenario.load(tmp_path / "rig.toml")
    assert back == sc
    assert back.chain == ("quantizer", "saturation", "dead_zone", "drive")
    assert back.plant.damping == "structural"
    # A file of the earlier layout, without `chain`, has the paper's order.
    assert fq.scenarios.paper("pid").chain == ("saturation", "quantizer", "dead_zone", "drive")


@pytest.mark.parametrize(
    ("plant", "name", "words"),
    [
        ({"damping": "viscous"}, "plant.damping", "one of absolute or structural"),
        ({"c": -0.1}, "plant.c", "0"),
    ],
)
def test_bad_damping_is_named(plant: dict[str, object], name: str, words: str) -> None:
    rig = fq.scenarios.rig("pid")
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(rig.replace(plant=rig.plant.replace(**plant)))
    assert e.value.name == name
    assert words in str(e.value)


def test_the_hub_carries_the_flexible_link_module() -> None:
    # SRV02 high gear, no load: Jeq = 2.08e-3; the module adds about 2e-4.
    assert fq.scenarios.rig("none").plant.I == pytest.approx(2.08e-3 + 2e-4, rel=1e-12)


def test_a_voltage_step_on_a_rigid_link_is_the_first_order_lag() -> None:
    """With a link of negligible mass (rho and c 1e-6 of the rig's), the hub
    is a rigid body: J w' = k V - b w with J = I + rho L^3 / 3 and b the
    motor's damping (the link's damping is structural: no drag on a rigid
    rotation), so w(t) = w_inf (1 - exp(-t b / J)) exactly. The scheme
    integrates the plant exactly for a held torque; the back-EMF sees each
    step's mean rate (trapezoidal), an O((dt b / J)^2) ~ 1e-5 relative error at dt = 0.1 ms."""
    sc = _open_loop(6.0, t_end=0.3, scheme="implicit")
    sc = sc.replace(plant=sc.plant.replace(rho=sc.plant.rho * 1e-6, c=sc.plant.c * 1e-6))
    res = fq.simulate(sc)
    J = sc.plant.rigid_inertia
    b = DAMPING
    w_inf = 6.0 * TORQUE_PER_VOLT / b
    exact = w_inf * (1.0 - np.exp(-res.t * b / J))
    assert np.max(np.abs(res.theta_dot - exact)) < 1e-4 * w_inf


def test_the_current_limit_caps_the_torque() -> None:
    # A gain-3 amplifier puts 24 V on the motor: 9.2 A asked, 4 A given.
    res = fq.simulate(_open_loop(10.0, t_end=0.01, drive=fq.MotorDrive(amp_gain=3.0)))
    assert res.tau[0] == pytest.approx(C_AMP * MOTOR.i_max, rel=1e-12)
    assert res.tau[0] == pytest.approx(1.336, abs=1e-3)


def test_back_emf_step_converges_at_second_order_in_dt() -> None:
    """The voltage held over a 1 ms period, the torque solved per plant step
    with the step's mean rate: the error of theta falls as dt^2 (the plant
    itself is integrated exactly). Smooth chain (no quantizer, dead zone or
    sensors) so that nothing but the drive's rule depends on dt."""
    base = fq.scenarios.rig("pid").replace(quantizer=None, dead_zone=None, sensors=None, t_end=1.0)

    def theta(m: int) -> np.ndarray:
        dt = 1e-3 / m
        res = fq.simulate(base.replace(dt=dt, stride=m))
        return res.theta

    ref = theta(64)
    errs = [np.max(np.abs(theta(m) - ref)) for m in (2, 4, 8)]
    orders = [math.log2(a / b) for a, b in zip(errs, errs[1:], strict=False)]
    assert min(orders) > 1.8, (errs, orders)


def test_implicit_loop_includes_the_back_emf() -> None:
    """ts = None with a motor: the step's torque solves the law, the chain and
    the back-EMF of the rate it produces. Against the same run at a finer
    step, the error falls with dt (first order: the loop is backward Euler in
    the control), and the torque obeys the drive's law at the step's rate."""
    base = fq.scenarios.rig("pid").replace(
        quantizer=None, dead_zone=None, sensors=None, saturation=None, ts=None, t_end=1.0
    )
    steps = (5e-4, 2.5e-4, 1.25e-4, 2.5e-5)
    runs = {dt: fq.simulate(base.replace(dt=dt, stride=round(1e-3 / dt))) for dt in steps}
    ref = runs[2.5e-5].theta
    errs = [np.max(np.abs(runs[dt].theta - ref)) for dt in steps[:3]]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-3 * np.max(np.abs(ref))


def test_free_oscillation_with_the_hub_held_is_the_measured_one() -> None:
    """docs/user_guide/rig.md: the link held at the hub oscillates at 18.49 rad/s (2.94 Hz)
    with damping ratio 0.034. The preset's EI is set to that frequency and its
    c = 2 rho omega zeta from that ratio; a run with the hub held (an inertia
    1e9 times the link's) released from the static shape under a uniform load
    (nearly the first mode) recovers both from its tip signal. The physical
    cross-section's EI is 19% stiffer: 3.49 Hz."""
    plant = fq.scenarios.rig("none").plant
    w1 = fq.natural_frequencies(plant, 16, 1, clamped_hub=True)[0]
    assert w1 == pytest.approx(18.49, rel=1e-4)
    physical = plant.replace(EI=0.186)
    w_phys = fq.natural_frequencies(physical, 16, 1, clamped_hub=True)[0]
    assert w_phys / (2 * np.pi) == pytest.approx(3.49, abs=0.01)

    L = plant.L
    shape = [0.0, 0.0, 6 * L**2, -4 * L, 1.0]  # z^2 (6 L^2 - 4 L z + z^2)
    scale = 0.01 / (3 * L**4)  # 1 cm at the tip
    sc = fq.scenarios.rig("none").replace(
        plant=plant.replace(I=1e9 * plant.rigid_inertia),
        initial=fq.PolynomialState(alpha=tuple(scale * a for a in shape)),
        controller=fq.NoControl(),
        quantizer=None,
        dead_zone=None,
        saturation=None,
        sensors=None,
        ts=None,
        dt=1e-4,
        stride=1,
        t_end=4.0,
    )
    res = fq.simulate(sc)
    t, tip = res.t, res.tip
    # Upward zero crossings, interpolated: the damped period.
    k = np.nonzero((tip[:-1] < 0) & (tip[1:] >= 0))[0]
    tc = t[k] - tip[k] * (t[k + 1] - t[k]) / (tip[k + 1] - tip[k])
    wd = 2 * np.pi / np.mean(np.diff(tc))
    # Log decrement between the maxima of successive cycles.
    peaks = np.array([tip[a:b].max() for a, b in zip(k[:-1], k[1:], strict=False)])
    delta = np.mean(np.diff(np.log(peaks)))
    zeta = -delta / math.sqrt(4 * np.pi**2 + delta**2)
    assert zeta == pytest.approx(0.034, rel=0.02)
    assert wd / math.sqrt(1 - zeta**2) == pytest.approx(18.49, rel=2e-3)


@pytest.mark.parametrize("method", fq.scenarios.METHODS)
def test_rig_runs_within_its_limits_in_every_record(method: str) -> None:
    sc = fq.scenarios.rig(method)
    res = fq.simulate(sc)
    assert res.success
    assert res.command_unit == "V"
    sat = sc.saturation
    assert sat is not None
    assert np.all(np.abs(res.v) <= max(-sat.lo, sat.hi))
    # The current limit: |tau + beq w| = c |i| <= c i_max at every instant.
    assert np.all(np.abs(res.tau + MOTOR.beq * res.theta_dot) <= C_AMP * MOTOR.i_max * (1 + 1e-12))
    # The encoder's reading is a whole number of counts.
    assert sc.sensors is not None
    count = 2 * np.pi / sc.sensors.encoder_counts
    n = res.theta_measured / count
    np.testing.assert_allclose(n, np.round(n), atol=1e-6)
    assert np.all(np.isfinite(res.theta_dot_estimated))
    if method != "none":
        assert np.max(np.abs(res.theta)) > 0.5 * sc.theta_d


def test_the_sensors_record_what_the_controller_read_and_only_they() -> None:
    sc = fq.scenarios.rig("pid").replace(t_end=0.05)
    read = ["theta_measured", "theta_dot_estimated", "tip_measured"]
    res = fq.simulate(sc)
    assert [s.name for s in res.declared] == ["integral", *read]
    assert all(np.all(np.isfinite(res.outputs[n])) for n in read)
    assert list(fq.simulate(sc.replace(sensors=None)).outputs) == ["integral"]


def _rate_loop_limit(J: float, ts: float, wc: float, zeta: float) -> float:
    """The rate gain K [N m s/rad] at which the sampled loop tau = -K w_hat
    of a hub of inertia J damped by the motor, with the filtered-derivative
    estimate w_hat of the held angle, loses stability: built from scratch
    (the plant and filter in one state space, exactly discretised with the
    torque held, the feedback closed at the samples) and found by bisection
    on the spectral radius (the angle's own eigenvalue 1 left out)."""
    A = np.array(
        [[0, 1, 0, 0], [0, -DAMPING / J, 0, 0], [0, 0, 0, 1], [1, 0, -(wc**2), -2 * zeta * wc]],
        dtype=float,
    )
    B = np.array([0, 1 / J, 0, 0])
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A, B
    E = scipy.linalg.expm(M * ts)
    Ad, Bd = E[:4, :4], E[:4, 4]
    C = np.array([0, 0, 0, wc**2])

    def unstable(K: float) -> bool:
        ev = np.linalg.eigvals(Ad - np.outer(Bd, K * C))
        ev = ev[np.abs(ev - 1) > 1e-9]
        return bool(np.max(np.abs(ev)) > 1 + 1e-12)

    lo, hi = 0.0, 100.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return lo


def test_the_preset_rate_gain_is_half_the_sampled_loops_limit() -> None:
    sc = fq.scenarios.rig("pid")
    assert sc.sensors is not None and sc.ts is not None
    k_max = _rate_loop_limit(sc.plant.I, sc.ts, sc.sensors.rate_cutoff, sc.sensors.rate_damping)
    assert k_max == pytest.approx(1.2305, abs=2e-3)
    assert isinstance(sc.controller, fq.PIDController)
    assert sc.controller.kd == pytest.approx(k_max / 2, rel=2e-3)
    # The paper's rate gains are beyond the limit: that is why they chatter.
    paper = {m: fq.scenarios.paper(m).controller for m in ("pid", "adaptive", "proposed")}
    assert paper["pid"].kd > 4 * k_max
    assert paper["adaptive"].k > k_max
    assert paper["proposed"].k > 8 * k_max


def test_the_papers_pid_gains_chatter_on_the_rig_and_the_presets_do_not() -> None:
    sc = fq.scenarios.rig("pid").replace(t_end=4.0)
    paper_kd = fq.scenarios.paper("pid").controller.kd

    def at_limit(s: fq.Scenario) -> float:
        res = fq.simulate(s)
        late = res.t > 2.0
        return float(np.mean(np.abs(res.v[late]) >= 0.5 * np.max(np.abs(res.v))))

    assert at_limit(sc.set("controller.kd", paper_kd)) > 0.5
    assert at_limit(sc) < 0.01


def test_sensor_noise_is_seeded_per_sample_and_reproducible() -> None:
    # The adaptive law reads the strain gauge (its k1 and T_hat terms); with
    # the paper's k1 = 0.01 the gauge's noise stays below the quantizer's
    # first level and leaves no trace, so k1 = 1 here, and 0.2 V of noise.
    sc = fq.scenarios.rig("adaptive").replace(t_end=2.0).set("controller.k1", 1.0)
    sc = sc.set("sensors.gauge_noise", 0.2).set("sensors.seed", 1)
    k = sc.controller.k
    space = {"controller.k": [k, k, k]}
    one = fq.sweep(sc, space, seed=4, threads=1, progress=False)
    two = fq.sweep(sc, space, seed=4, threads=2, progress=False, chunk_size=1)
    cols = ["tip_max_m", "tip_steady_m", "steady_state_error_rad", "settling_time_s"]
    np.testing.assert_array_equal(one[cols].to_numpy(), two[cols].to_numpy())
    # Same gains, different noise realisations.
    assert one["tip_steady_m"].nunique() == 3
    # A sample's run is the scenario with its noise seed.
    i = 2
    alone = fq.simulate(sc.set("sensors.seed", noise_seed(4, i))).metrics()
    for c in cols:
        assert alone[c] == one.loc[one["sample"] == i, c].item()


@pytest.mark.parametrize(
    ("change", "name", "words"),
    [
        ({"drive": fq.MotorDrive(rm=-2.6)}, "drive.rm", "> 0"),
        ({"drive": fq.MotorDrive(i_max=0.0)}, "drive.i_max", "> 0"),
        ({"drive": fq.MotorDrive(eta_g=1.2)}, "drive.eta_g", "(0, 1]"),
        (
            {"sensors": fq.EncoderGauge(encoder_counts=0)},
            "sensors.encoder_counts",
            "integer in [1,",
        ),
        ({"chain": ("quantizer", "quantizer")}, "chain.2", "once"),
        (
            {"chain": ("quantiser", "dead_zone")},
            "chain.1",
            "saturation, quantizer, dead_zone, drive",
        ),
        ({"chain": ("drive", "quantizer", "saturation", "dead_zone")}, "chain.1", "last"),
        ({"chain": ("quantizer", "dead_zone")}, "chain", "saturation"),
        ({"sensors": fq.EncoderGauge(rate_cutoff=4000.0)}, "sensors.rate_cutoff", "Nyquist"),
        ({"sensors": fq.EncoderGauge(gauge_noise=0.1)}, "sensors.seed", "seeded"),
        ({"ts": None}, "sensors", "sampled loop"),
        ({"saturation": fq.Saturation(lo=1.0, hi=-1.0)}, "saturation.hi", "> saturation.lo"),
        ({"command_gain": 0.0}, "command_gain", "> 0"),
    ],
)
def test_bad_rig_parameters_are_named(change: dict[str, object], name: str, words: str) -> None:
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(fq.scenarios.rig("pid").replace(**change))
    assert e.value.name == name
    assert words in str(e.value)


def test_the_lowest_poles_are_those_of_quansers_one_mode_model() -> None:
    """Quanser's lumped model of the rig: the hub (Jeq, damped by the motor)
    and a rigid link of inertia Jl = m L^2 / 3 on a torsional spring Ks whose
    frequency with the hub held is the measured one, Ks = Jl omega^2 = 1.30 N
    m/rad. docs/user_guide/rig.md gives its poles as 0, -8.17 +- 22.52j and -24.07 1/s, which
    the lumped model with Quanser's Jeq = 2.08e-3 reproduces. Our hub also
    carries the flexible-link module (2.28e-3 in all): the same lumped model
    with that hub moves the real pole to -21.6 and the pair to -7.62 +-
    22.91j. The distributed model (the export of the rig scenario, whose
    motor input puts the back-EMF into the damping) has its real pole within
    1% of that (-21.77) and its pair within 5% (-8.30 +- 22.01j, 4.7% away:
    the one-mode model is a reduction, its link a rigid body of inertia
    m L^2 / 3 on a spring, and the structural damping of the distributed link
    is not in it); the next is the second bending mode at 118 rad/s, where
    the one-mode reduction no longer applies."""
    sc = fq.scenarios.rig("none")
    jl = 0.065 * sc.plant.L**2 / 3
    ks = jl * 18.49**2
    assert ks == pytest.approx(1.30, abs=0.01)

    def lumped(jeq: float) -> np.ndarray:
        a = np.zeros((4, 4))  # (theta, alpha, theta_dot, alpha_dot), alpha the link's angle
        a[0, 2] = a[1, 3] = 1.0
        a[2, 1], a[2, 2] = ks / jeq, -DAMPING / jeq
        a[3, 1], a[3, 2] = -ks / jeq - ks / jl, DAMPING / jeq
        return np.sort_complex(np.linalg.eigvals(a))

    quanser = np.sort_complex(np.array([-24.07, -8.17 - 22.52j, -8.17 + 22.52j, 0.0]))
    np.testing.assert_allclose(lumped(2.08e-3), quanser, atol=0.02)
    with_module = lumped(sc.plant.I)

    ours = fq.lti(sc).poles()
    ours = ours[np.argsort(np.abs(ours))]
    assert abs(ours[0]) < 1e-9
    low = np.sort_complex(ours[1:4])
    assert abs(low[0] - with_module[0]) <= 0.01 * abs(with_module[0])
    assert np.all(np.abs(low[1:] - with_module[1:3]) <= 0.05 * np.abs(with_module[1:3]))
    assert abs(ours[4]) > 100.0


def test_a_law_naming_a_signal_no_sensor_gives_is_refused_with_sensors() -> None:
    rig = fq.scenarios.rig("none")
    linear = fq.LinearController.gain([1.0, -0.5], inputs=("theta", "root_curvature"))
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(rig.replace(controller=linear))
    assert e.value.name == "controller.inputs.2"
    assert "no sensor gives" in str(e.value) and "tip_dot" in str(e.value)
    expr = fq.ExpressionController(command="-2*(theta - theta_d) - 0.1*tip_slope")
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(rig.replace(controller=expr))
    assert e.value.name == "controller.command"
    # What the sensors give is allowed, and without sensors every signal is.
    fine = fq.ExpressionController(command="-2*(theta - theta_d) - 0.2*theta_dot - tip_dot")
    assert fq.simulate(rig.replace(controller=fine, t_end=0.2)).success
    assert fq.simulate(rig.replace(controller=expr, sensors=None, t_end=0.2)).success


def test_plots_name_the_chain_in_its_order() -> None:
    from flexquant.plotting import chain_labels

    assert chain_labels(fq.scenarios.rig("pid")) == ("sat(Q(u_d))", "motor(D(v))")
    assert chain_labels(fq.scenarios.paper("pid")) == ("Q(u_d)", "D(v)")
    paper_order = fq.scenarios.rig("pid").replace(
        chain=("saturation", "quantizer", "dead_zone", "drive")
    )
    assert chain_labels(paper_order) == ("Q(sat(u_d))", "motor(D(v))")
    assert chain_labels(fq.Scenario()) == ("u_d", "v")


def test_coulomb_friction_holds_a_small_voltage_and_brakes_a_large_one() -> None:
    """A friction of 0.05 N m at the hub: 0.3 V on the motor (0.0385 N m at
    rest) does not move the hub, which stays exactly at rest; 10 V turns it
    at (10 k - tau_c) / b, the no-load speed less the friction's share.
    Back at 0.3 V from that speed, the hub stops and stays stopped."""
    tau_c = 0.05
    drive = fq.MotorDrive(tau_c=tau_c)
    held = fq.simulate(_open_loop(0.3, t_end=1.0, drive=drive))
    assert np.max(np.abs(held.theta)) == 0.0
    assert np.max(np.abs(held.tau)) == 0.0
    run = fq.simulate(_open_loop(10.0, t_end=8.0, drive=drive))
    w = (10.0 * TORQUE_PER_VOLT - tau_c) / DAMPING
    assert run.theta_dot[-1] == pytest.approx(w, rel=1e-5)
    # A series of 1 ms samples: 10 V for 4 s, then 0.3 V.
    series = fq.OpenLoop(torque=tuple([10.0] * 4000 + [0.3] * 4001), dt=1e-3)
    stop = fq.simulate(_open_loop(0.0, t_end=8.0, drive=drive).replace(controller=series))
    late = stop.t > 6.0
    # Stuck at each step's end; within a step the ringing link moves the
    # hub by ~1e-12 rad (measured: 8e-9 rad over 2 s, against the
    # encoder's 1.5e-3 rad count).
    assert np.ptp(stop.theta[late]) < 1e-7
    assert np.max(np.abs(stop.theta_dot[late])) < 1e-9


def test_friction_must_not_be_negative() -> None:
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(_open_loop(1.0, t_end=0.01, drive=fq.MotorDrive(tau_c=-0.1)))
    assert e.value.name == "drive.tau_c"


def test_the_proposed_law_settles_on_the_rig_with_its_boundary_layer() -> None:
    """The rig preset's w = 100 (twice the smallest w with which it settles):
    the proposed law reaches within the experiment's 0.0586 rad of theta_d
    and settles within 10 s, its command off the DAC's limits after 5 s but
    at them for a third of its rise; with
    w = 903, which bounds the command's slope at the start to the rate
    loop's limit, it stalls more than 0.1 rad short; with w = 30 it
    chatters at the DAC's limits."""
    sc = fq.scenarios.rig("proposed")

    def run(s: fq.Scenario) -> tuple[dict[str, float], float]:
        res = fq.simulate(s)
        late = res.t > 5.0
        return res.metrics(), float(np.mean(np.abs(res.v[late]) >= 9.99))

    m, chatter = run(sc)
    assert m["steady_state_error_rad"] < 0.0586
    assert math.isfinite(m["settling_time_s"])
    assert chatter == 0.0
    # It gets there by switching between the DAC's limits while it rises
    # (REPRODUCTION.md): a third of the run at +-10 V.
    rise = fq.simulate(sc.replace(t_end=3.0))
    assert np.mean(np.abs(rise.v) >= 9.99) > 0.3
    m, _ = run(sc.set("controller.w", 903.0))
    assert m["steady_state_error_rad"] > 0.1
    _, chatter = run(sc.set("controller.w", 30.0))
    assert chatter > 0.9


def test_the_repr_names_the_whole_loop_in_its_order() -> None:
    text = repr(fq.scenarios.rig("pid"))
    chain = (
        "EncoderGauge -> PIDController -> HysteresisQuantizer -> Saturation -> DeadZone -> "
        "MotorDrive"
    )
    assert chain in text
    assert "PIDController -> HysteresisQuantizer -> DeadZone -> DirectDrive" in repr(
        fq.scenarios.paper("pid")
    )


def test_a_sweep_runs_the_chain_in_the_scenarios_order() -> None:
    sc = fq.scenarios.rig("pid").replace(t_end=2.0)
    paper_order = sc.replace(chain=("saturation", "quantizer", "dead_zone", "drive"))
    space = {"controller.kp": [20.0]}
    for s in (sc, paper_order):
        row = fq.sweep(s, space, progress=False, threads=1)
        assert row["tip_max_m"].item() == fq.simulate(s).metrics()["tip_max_m"]
    assert fq.simulate(sc).metrics()["tip_max_m"] != fq.simulate(paper_order).metrics()["tip_max_m"]
