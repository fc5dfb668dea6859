"""The exported LTI model (flexquant.lti) against the simulator: poles against
the natural frequencies and the modal damping, frequency responses against
runs driven by sinusoids, a step against a run, modal truncation and its
static correction, and the named errors."""

from __future__ import annotations

import sys

import flexquant as fq
import numpy as np
import pytest
from scipy import linalg, signal

PLANT = fq.PlantParams()
#: At rest, undisturbed, ideal chain: the linear plant alone.
REST = fq.Scenario(
    plant=PLANT, initial=fq.PolynomialState(alpha=(0.0,)), disturbance=fq.NoDisturbance()
)


def _flexible_poles(p: np.ndarray) -> np.ndarray:
    up = p[p.imag > 1e-6]
    return up[np.argsort(up.imag)]


def test_undamped_poles_are_the_natural_frequencies():
    undamped = PLANT.replace(c=0.0)
    sys_ = fq.lti(REST.replace(plant=undamped))
    p = sys_.poles()
    n_flex = sys_.mass.shape[0] - 1
    w = fq.natural_frequencies(undamped, REST.n_nodes, count=n_flex)
    # eig of the non-symmetric A against the symmetric dense solve: both
    # round at about eps |A| ~ 2e-16 * omega_max^2 / omega, 1e-9 relative on
    # the first mode (4.5e-11 measured).
    np.testing.assert_allclose(_flexible_poles(p).imag, w, rtol=1e-9)
    assert np.abs(p.real).max() < 1e-9 * w.max()
    # The rigid mode: a double pole at 0.
    assert np.sum(np.abs(p) < 1e-6) == 2


def test_damped_poles_carry_the_modal_damping():
    sys_ = fq.lti(REST)
    w, zeta = fq.linear.modal_damping(sys_)
    # Two dense eigen-solves of the same pencil: each fixes omega_k^2 to
    # about eps (omega_max / omega_k)^2, 3e-9 on mode 1 (1.8e-9 measured).
    np.testing.assert_allclose(w, fq.natural_frequencies(PLANT, REST.n_nodes, count=w.size),
                               rtol=1e-8)  # fmt: skip
    up = _flexible_poles(sys_.poles())[:10]
    # With the diagonal of the modal damping alone the poles are
    # -zeta w +- i w sqrt(1 - zeta^2); the off-diagonal terms (C is not
    # proportional to M: the hub's own inertia is undamped) shift them at
    # second order, c_kj^2 / (w_k^2 - w_j^2): 6e-6 on mode 1, which couples
    # to the rigid mode, 1e-11 above. 1e-4 leaves a margin of 20.
    np.testing.assert_allclose(up.real, -zeta[:10] * w[:10], rtol=1e-4)
    np.testing.assert_allclose(up.imag, w[:10] * np.sqrt(1 - zeta[:10] ** 2), rtol=1e-4)
    # The damping c acts on kappa_t = alpha_t + z theta_t, so the rigid
    # rotation's rate decays too, at sigma = c (L^3/3) / (I + rho L^3/3)
    # (its modal damping; coupling shifts it at second order, as above).
    p = sys_.poles()
    real = np.sort(p[np.abs(p.imag) < 1e-6].real)
    sigma = PLANT.c * PLANT.L**3 / 3 / PLANT.rigid_inertia
    assert real.size == 2 and abs(real[1]) < 1e-9
    np.testing.assert_allclose(real[0], -sigma, rtol=1e-4)


def _sine_response(scheme: str, omega: float, dt: float, t_end: float):
    """A run driven by tau = A sin(omega t) from rest, and the complex gain
    of theta and tip fitted on its second half."""
    # Damping 100 times the paper's makes every transient decay by e^-15
    # before the fit window (the paper's c = 0.02 decays mode 1 in 16 s).
    plant = PLANT.replace(c=2.0)
    amp = 0.01
    n = int(round(t_end / dt))
    # Samples at the middle of each held interval: the held series is then
    # A sin(omega t) to (omega dt)^2 / 24 in amplitude and no phase.
    u = amp * np.sin(omega * (np.arange(n) + 0.5) * dt)
    sc = REST.replace(
        plant=plant,
        controller=fq.OpenLoop(torque=tuple(u), dt=dt),
        dt=dt,
        t_end=t_end,
        stride=1,
        scheme=scheme,
        store_profile=False,
    )
    res = fq.simulate(sc)
    m = res.t >= t_end / 2
    t = res.t[m]
    # The rigid mode adds a constant and a drift to theta.
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), t])
    gains = {}
    for name in ("theta", "tip"):
        co, *_ = np.linalg.lstsq(basis, getattr(res, name)[m], rcond=None)
        gains[name] = (co[0] + 1j * co[1]) / amp  # a sin + b cos = Im((a + ib) e^{i w t})
    return sc, gains


@pytest.mark.parametrize(
    ("scheme", "tol"),
    # Exponential: exact for a held torque; what is left is the held
    # series' (omega dt)^2 / 24 (3.8e-5 at 300 rad/s, measured 3.8e-5).
    # Trapezoidal: its phase error (omega dt)^2 / 12 per radian, amplified
    # near mode 2 at 158 rad/s (1.2e-4 measured at 150 rad/s).
    [("exponential", 1e-4), ("implicit", 1e-3)],
)
def test_frequency_response_matches_runs_driven_by_sinusoids(scheme, tol):
    dt = 1e-4
    for omega in (5.0, 20.0, 60.0, 150.0, 300.0):  # about modes 1 and 2 (32, 159 rad/s)
        sc, gains = _sine_response(scheme, omega, dt, t_end=3.0)
        model = fq.lti(sc, outputs=["theta", "tip"])
        for name, g_sim in gains.items():
            g = model.frequency_response(omega, "tau", name)[0]
            assert abs(abs(g_sim) / abs(g) - 1) < tol, (omega, name, "amplitude")
            assert abs(np.angle(g_sim / g)) < tol, (omega, name, "phase")


def test_step_of_the_export_matches_the_simulator():
    tau = 0.01
    sc = REST.replace(
        controller=fq.OpenLoop(torque=tau), t_end=1.0, stride=10, scheme="exponential"
    )
    res = fq.simulate(sc)
    model = fq.lti(sc, outputs=["theta", "theta_dot", "tip", "tip_dot"]).select(inputs=["tau"])
    _, y, _ = signal.lsim(model.to_scipy(), np.full(res.t.size, tau), res.t)
    # The exponential scheme steps the linear plant exactly for a held
    # torque, and lsim steps the export exactly for a constant input: only
    # the rounding of 10^4 steps separates them, on the scale of the state
    # vector, which theta dominates (0.8 rad here; 3e-11 of it measured).
    scale = np.abs(res.theta).max()
    for k, name in enumerate(model.outputs):
        if name == "tip_dot":
            continue  # not recorded by a run
        np.testing.assert_allclose(y[:, k], getattr(res, name), atol=1e-9 * scale, err_msg=name)
    # The trapezoidal rule converges at second order to it.
    errs = []
    for dt in (4e-4, 2e-4):
        r = fq.simulate(sc.replace(scheme="implicit", dt=dt, stride=int(round(1e-3 / dt))))
        _, yi, _ = signal.lsim(model.to_scipy(), np.full(r.t.size, tau), r.t)
        errs.append(np.abs(yi[:, 2] - r.tip).max() / np.abs(r.tip).max())
    assert errs[1] < 1e-2
    assert 3.0 < errs[0] / errs[1] < 5.0  # second order: 4


def test_modal_truncation_keeps_the_rigid_mode_and_corrects_the_static_gain():
    full = fq.lti(REST, outputs=["theta", "tip", "root_curvature"])
    n_flex = full.mass.shape[0] - 1
    every = fq.lti(REST, outputs=full.outputs, modes=n_flex)
    omegas = np.array([1.0, 30.0, 200.0, 2000.0])
    for out in full.outputs:
        # All modes: the same system in other coordinates. Rounding: the
        # eigen-solve's eps (omega_max / omega_1)^2 ~ 3e-9 on mode 1, times
        # the response's sensitivity near its resonance (30 rad/s, 1 / (2
        # zeta) ~ 250): 4e-8 measured there, 1e-12 elsewhere.
        np.testing.assert_allclose(
            every.frequency_response(omegas, "tau", out),
            full.frequency_response(omegas, "tau", out),
            rtol=1e-6,
        )
    two = fq.lti(REST, outputs=full.outputs, modes=2)
    raw = fq.lti(REST, outputs=full.outputs, modes=2, static_correction=False)
    assert two.n_states == 6 and two.frequencies is not None
    assert two.frequencies[0] == 0.0
    np.testing.assert_allclose(  # rounding as in test_damped_poles_carry_the_modal_damping
        two.frequencies[1:], fq.natural_frequencies(PLANT, REST.n_nodes, count=2), rtol=1e-8
    )
    # Its modes are the first two of the full model's; the dropped modes
    # couple to them only through the damping (second order, as above).
    np.testing.assert_allclose(
        _flexible_poles(two.poles()), _flexible_poles(full.poles())[:2], rtol=1e-5
    )
    # Below the first dropped mode (w_3 = 441 rad/s) the dropped modes
    # answer quasi-statically: undamped, the correction leaves (w / w_3)^2
    # of their share (the tip's 3e-4 becomes 4e-9). With damping, c couples
    # them to the rigid rotation, whose rate grows like 1 / w: at 5 rad/s the
    # correction still cuts the error 40-fold (tip and root curvature, torque
    # and load).
    w3 = fq.natural_frequencies(PLANT, REST.n_nodes, count=3)[2]
    for plant, omega in ((PLANT.replace(c=0.0), 5.0), (PLANT, 5.0)):
        sc = REST.replace(plant=plant)
        ref = fq.lti(sc, outputs=full.outputs)
        fixed = fq.lti(sc, outputs=full.outputs, modes=2)
        bare = fq.lti(sc, outputs=full.outputs, modes=2, static_correction=False)
        for inp in ("tau", "disturbance"):
            for out in ("tip", "root_curvature"):
                g = ref.frequency_response(omega, inp, out)[0]
                err_fixed = abs(fixed.frequency_response(omega, inp, out)[0] / g - 1)
                err_bare = abs(bare.frequency_response(omega, inp, out)[0] / g - 1)
                assert err_bare > 1e-4, (inp, out)  # the dropped modes' share is visible
                if plant.c == 0.0:
                    # plus the rounding of the modes, 3e-9 (as above)
                    assert err_fixed < 2 * (omega / w3) ** 2 * err_bare + 1e-8, (inp, out)
                else:
                    assert err_fixed < err_bare / 10, (inp, out)
    np.testing.assert_array_equal(two.d, two.static_residual)
    np.testing.assert_array_equal(raw.d, 0.0)


def test_outputs_are_named_from_the_core_and_read_the_state():
    model = fq.lti(REST)
    # Every signal a controller reads off the state; the held ones (the
    # torque of the last step) are the loop's, not outputs of the plant.
    off_state = tuple(s.name for s in fq.MEASURED if not s.held)
    assert model.outputs == off_state
    assert "tip_dot" in model.outputs and "root_curvature" in model.outputs
    assert "tau_last" not in model.outputs
    with pytest.raises(fq.InvalidParameterError, match="outputs"):
        fq.lti(REST, outputs=("tau_last",))
    assert model.inputs == ("tau", "disturbance")
    assert model.states[0] == "alpha_1" and model.states[-1] == "theta_dot"
    # The disturbance channel: a uniform load of 1 N/m is the profile by
    # default; twice the profile doubles its column, the torque's is kept.
    double = fq.lti(REST, disturbance_profile=2.0)
    np.testing.assert_allclose(double.b[:, 1], 2 * model.b[:, 1], rtol=1e-14)
    np.testing.assert_array_equal(double.b[:, 0], model.b[:, 0])
    z = fq.config.grid(REST.n_nodes, PLANT.L)
    lin = fq.lti(REST, disturbance_profile=lambda z: z)
    np.testing.assert_allclose(fq.lti(REST, disturbance_profile=z).b, lin.b, rtol=0, atol=0)
    # A node by name, and the rates of positions.
    nodes = fq.lti(REST, outputs=["alpha_16", "alpha_dot_16", "tip", "tip_dot"])
    np.testing.assert_array_equal(nodes.c[0], nodes.c[2])
    np.testing.assert_array_equal(nodes.c[1], nodes.c[3])


def test_disturbance_channel_matches_a_run_under_a_uniform_load():
    load = fq.SeparableDisturbance(profile=1.0, series=(0.05, 0.05), dt=1.0)
    sc = REST.replace(disturbance=load, t_end=0.5, scheme="exponential", stride=10)
    res = fq.simulate(sc)
    model = fq.lti(sc, outputs=["tip"]).select(inputs=["disturbance"])
    _, y, _ = signal.lsim(model.to_scipy(), np.full(res.t.size, 0.05), res.t)
    # Exact for a constant load on both sides: rounding of 5000 steps on
    # the state's scale, max |theta| (1.6e-9 of it measured).
    scale = np.abs(res.theta).max()
    np.testing.assert_allclose(y, res.tip, atol=1e-8 * scale)


def test_bad_requests_are_refused_with_a_named_error():
    with pytest.raises(fq.InvalidParameterError, match="tip_dot") as e:
        fq.lti(REST, outputs=["tip", "nope"])
    assert e.value.name == "outputs"
    n_flex = fq.lti(REST).mass.shape[0] - 1
    for bad in (0, n_flex + 1, 2.5, True):
        with pytest.raises(fq.InvalidParameterError) as e:
            fq.lti(REST, modes=bad)
        assert e.value.name == "modes"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.lti(REST, disturbance_profile=np.ones(3))
    assert e.value.name == "disturbance_profile"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.lti("paper")  # type: ignore[arg-type]
    assert e.value.name == "system"
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.lti(REST).frequency_response(1.0, "tau", "nope")
    assert e.value.name == "output"


def test_to_control_names_every_signal_and_says_what_is_missing(monkeypatch):
    control = pytest.importorskip("control")
    model = fq.lti(REST, modes=3)
    ss = model.to_control()
    assert isinstance(ss, control.StateSpace)
    assert ss.input_labels == list(model.inputs)
    assert ss.output_labels == list(model.outputs)
    assert ss.state_labels == list(model.states)
    np.testing.assert_allclose(np.sort_complex(ss.poles()), np.sort_complex(model.poles()),
                               rtol=1e-9)  # fmt: skip
    monkeypatch.setitem(sys.modules, "control", None)
    with pytest.raises(ImportError, match="pip install control"):
        model.to_control()
    # SciPy's needs nothing more.
    assert model.to_scipy().A.shape == model.a.shape


def test_matrix_exponential_of_the_export_is_the_exponential_step():
    """The export and the exponential scheme are one discretisation: the
    state after one held step of unit torque is the export's ZOH column."""
    dt = 1e-3
    model = fq.lti(REST)
    n = model.n_states
    z = np.zeros((n + 1, n + 1))
    z[:n, :n] = model.a * dt
    z[:n, n] = model.b[:, 0] * dt
    gamma = linalg.expm(z)[:n, n]
    sc = REST.replace(controller=fq.OpenLoop(torque=1.0), dt=dt, t_end=dt, stride=1,
                      scheme="exponential")  # fmt: skip
    res = fq.simulate(sc)
    i_theta = model.states.index("theta")
    i_tip = model.states.index(f"alpha_{REST.n_nodes}")
    # Rounding of two matrix exponentials of norm ~ 1e2 (|A dt|_1).
    np.testing.assert_allclose(res.theta[-1], gamma[i_theta], rtol=1e-10)
    np.testing.assert_allclose(res.tip[-1], gamma[i_tip], rtol=1e-9)


def test_a_motor_drive_adds_its_command_input_with_its_back_emf():
    """The rig's motor drive: the export's `command` input (volts) and the
    motor's back-EMF in its damping, against runs driven by 2 V from rest."""
    sc0 = REST.replace(drive=fq.MotorDrive(), controller=fq.OpenLoop(torque=2.0), t_end=1.0,
                       stride=10, scheme="exponential")  # fmt: skip
    model = fq.lti(sc0, outputs=["theta", "theta_dot", "tip"])
    assert model.inputs == ("tau", "disturbance", "command")
    assert fq.lti(REST).inputs == ("tau", "disturbance")  # the direct drive: tau is the command
    errors = []
    for dt in (1e-4, 5e-5):
        res = fq.simulate(sc0.replace(dt=dt, stride=int(round(1e-3 / dt))))
        _, y, _ = signal.lsim(
            model.select(inputs=["command"]).to_scipy(), np.full(res.t.size, 2.0), res.t
        )
        errors.append(np.abs(y[:, 1] - res.theta_dot).max() / np.abs(res.theta_dot).max())
    # The run solves the back-EMF with each step's mean hub rate: second
    # order in dt (2.2e-7 and 5.4e-8 measured), where the export is exact.
    assert errors[0] < 1e-6
    assert 3.0 < errors[0] / errors[1] < 5.0
