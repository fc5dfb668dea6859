"""The drive stage (the chain's last: dead-zone output -> hub torque), and
the gain drive as the worked example of adding a kind (ARCHITECTURE.md)."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pytest

SHORT = {"t_end": 0.2, "dt": 1e-3, "n_nodes": 8, "stride": 1}


def bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).view(np.uint64)


def test_direct_drive_is_the_default_and_the_papers_chain():
    assert fq.Scenario().drive == fq.DirectDrive()
    assert fq.scenarios.paper("pid").drive == fq.DirectDrive()


def test_gain_drive_equals_a_scaled_open_loop_torque():
    a = fq.simulate(**SHORT, controller=fq.OpenLoop(0.3), drive=fq.GainDrive(k=2.0))
    b = fq.simulate(**SHORT, controller=fq.OpenLoop(0.6))
    for name in ("tau", "theta", "tip"):
        np.testing.assert_array_equal(bits(getattr(a, name)), bits(getattr(b, name)), name)
    np.testing.assert_array_equal(a.u_d, 0.3)


def test_gain_drive_in_the_implicit_loop_equals_scaled_gains():
    # With k = 2 (a power of two) k (-kp e - kd w - ki I) rounds exactly as
    # (-2 kp) e - (2 kd) w - (2 ki) I, so the two closed loops agree to the bit.
    pid = fq.PIDController(kp=20.0, ki=0.5, kd=5.0)
    a = fq.simulate(**SHORT, theta_d=0.2, controller=pid, drive=fq.GainDrive(k=2.0))
    b = fq.simulate(**SHORT, theta_d=0.2, controller=fq.PIDController(kp=40.0, ki=1.0, kd=10.0))
    for name in ("tau", "theta", "tip"):
        np.testing.assert_array_equal(bits(getattr(a, name)), bits(getattr(b, name)), name)


def test_gain_drive_acts_after_the_dead_zone():
    dz = fq.DeadZone(g=1.0, l1=0.2, l2=-0.2)
    r = fq.simulate(**SHORT, controller=fq.OpenLoop(0.5), dead_zone=dz, drive=fq.GainDrive(k=3.0))
    np.testing.assert_allclose(r.tau, 3.0 * (0.5 - 0.2), rtol=1e-15)


@pytest.mark.parametrize("k", [0.0, -1.0, float("nan")])
def test_gain_must_be_positive(k):
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.simulate(**SHORT, drive=fq.GainDrive(k=k))
    assert e.value.name == "drive.k"


def test_drive_is_stored_with_the_scenario(tmp_path):
    sc = fq.Scenario(drive=fq.GainDrive(k=0.5))
    assert sc.to_dict()["drive"] == {"kind": "gain", "k": 0.5}
    sc.save(tmp_path / "s.toml")
    assert fq.Scenario.load(tmp_path / "s.toml") == sc
    assert sc.set("drive.k", 4.0).drive == fq.GainDrive(k=4.0)
