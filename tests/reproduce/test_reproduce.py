"""Scenario presets, Table I metrics on signals with known answers, and the
reproduction pipeline and command line end to end."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import flexquant as fq
import numpy as np
import pytest
from flexquant.cli import main as cli_main
from flexquant.metrics import TABLE1_KEYS, settling_time, step_metrics
from flexquant.reproduce import PAPER_TABLE1, PAPER_TABLE2, RIG_EFFECTS, reproduce
from PIL import Image
from scipy.optimize import brentq

ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------ presets


@pytest.mark.parametrize("method", fq.scenarios.METHODS)
def test_paper_presets_hold_the_papers_numbers(method):
    sc = fq.scenarios.paper(method)
    assert sc.plant == fq.PlantParams(L=0.419, EI=0.157, T=0.01, I=0.0038, c=0.02, rho=0.1)
    assert sc.theta_d == pytest.approx(math.radians(15.0), rel=1e-15)
    assert sc.dead_zone == fq.DeadZone(g=1.0, l1=0.2, l2=-0.2)
    assert isinstance(sc.quantizer, fq.HysteresisQuantizer)
    assert sc.disturbance == fq.SineDisturbance(offset=0.6, amplitudes=(1.0, 1.0, 1.0),
                                                omega=math.pi, scale=0.01)  # fmt: skip
    assert sc.initial == fq.PolynomialState(alpha=(0.0, 0.0, 0.5), alpha_dot=(), theta=0.0)
    assert sc.t_end == 10.0


def test_paper_gains():
    p = fq.scenarios.paper("proposed").controller
    assert (p.k, p.k_theta, p.beta, p.k1, p.o2, p.w) == (10.0, 90.0, 0.18, 0.1, 0.01, 0.01)
    pid = fq.scenarios.paper("pid").controller
    assert (pid.kp, pid.ki, pid.kd) == (20.0, 0.01, 5.0)
    a = fq.scenarios.paper("adaptive").controller
    assert (a.k, a.k1, a.beta, a.k_theta) == (1.8, 0.01, 0.02, 4.7)
    assert isinstance(fq.scenarios.paper("none").controller, fq.NoControl)


def test_quanser_preset_has_the_rigs_dead_zone_and_rate():
    sc = fq.scenarios.quanser("pid")
    assert (sc.dead_zone.l1, sc.dead_zone.l2) == (0.1, -0.2)
    assert sc.ts == 1e-3
    with pytest.raises(fq.InvalidParameterError) as e:
        fq.scenarios.paper("lqr")
    assert e.value.name == "method"


def test_tip_max_is_the_initial_tip_deflection():
    res = fq.simulate(fq.scenarios.paper("none").replace(t_end=0.2, dt=1e-4))
    # Table I's 0.0878 m is alpha(L, 0) = 0.5 L^2 on every row.
    assert res.metrics()["tip_max_m"] == pytest.approx(0.5 * 0.419**2, rel=1e-12)


# ------------------------------------------------------------------ metrics


def second_order_step(zeta: float, wn: float, t: np.ndarray, y_final: float) -> np.ndarray:
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return y_final * (1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2))


def test_metrics_of_an_underdamped_step_match_the_closed_form():
    zeta, wn, yf = 0.5, 10.0, 0.3
    t = np.linspace(0.0, 10.0, 200_001)
    y = second_order_step(zeta, wn, t, yf)
    m = step_metrics(t, y, np.zeros_like(t), yf, settle_band=0.02, steady_window_s=1.0)
    # Overshoot of a second-order step: exp(-pi zeta / sqrt(1 - zeta^2)).
    assert m["overshoot_pct"] == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6
    )
    # Settling: the exact last exit from the 2% band, by root-finding |y - yf| = 0.02 yf
    # on the continuous signal between the envelope's own crossing time and one
    # half period before it; the recorded answer may be late by one grid step (5e-5 s).
    t_env = -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn)
    half = math.pi / (wn * math.sqrt(1 - zeta**2))

    def gap(s):
        return abs(second_order_step(zeta, wn, np.array([s]), yf)[0] - yf) - 0.02 * yf

    grid = np.linspace(t_env - half, t_env, 2001)
    last = grid[np.flatnonzero(np.array([gap(s) for s in grid]) > 0)[-1]]
    exact = brentq(gap, last, last + (grid[1] - grid[0]))
    assert exact <= m["settling_time_s"] <= exact + 5e-5 + 1e-12
    assert m["steady_state_error_rad"] < 1e-12


def test_metrics_of_a_monotone_step_and_an_unsettled_one():
    t = np.linspace(0.0, 10.0, 10_001)
    y = 1.0 - np.exp(-t)  # first-order lag: no overshoot, 2% at t = ln 50
    m = step_metrics(t, y, 0.1 * np.cos(t), 1.0)
    assert m["overshoot_pct"] == 0.0
    assert m["settling_time_s"] == pytest.approx(math.log(50.0), abs=1e-3)
    assert m["tip_max_m"] == pytest.approx(0.1)
    assert m["tip_peak_to_peak_m"] == pytest.approx(0.2, rel=1e-4)
    assert m["steady_state_error_rad"] == pytest.approx(np.mean(np.exp(-t[t >= 9.0])), rel=1e-12)
    slow = 1.0 - np.exp(-0.1 * t)
    assert math.isnan(settling_time(t, slow, 1.0, 0.02))
    with pytest.raises(ValueError, match="settle_band"):
        step_metrics(t, y, y, 1.0, settle_band=1.5)


# ------------------------------------------------------------------ pipeline


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    # A shortened horizon and a coarser step keep the end-to-end test quick.
    res = reproduce(out, t_end=1.5)
    return out, res


def test_reproduce_writes_every_file(reproduced):
    out, res = reproduced
    names = {p.name for p in res["files"]}
    expected = {"table1.csv", "table1.md", "table2.csv", "table2.md",
                "table2_effects.csv", "table2_effects.md"} | {
        f"fig{i}_{s}.png"
        for i, s in [(3, "alpha_no_control"), (4, "kappa_no_control"), (5, "alpha_proposed"),
                     (6, "kappa_proposed"), (7, "tip_deflection"), (8, "hub_angle"),
                     (9, "displacement_tip"), (10, "control_signals"),
                     (11, "quantized_signal"), (13, "rig_hub_angle"),
                     (14, "rig_tip_deflection"), (15, "rig_control_voltage")]
    }  # fmt: skip
    assert names == expected
    for name in expected:
        assert (out / name).stat().st_size > 0


def test_figures_are_images_of_the_expected_size(reproduced):
    out, _ = reproduced
    for png in sorted(out.glob("fig*.png")):
        with Image.open(png) as im:
            assert im.format == "PNG"
            assert im.size in {(700, 500), (700, 400)}, (png.name, im.size)
            # Not a blank canvas: a real plot has many distinct colours.
            assert len(im.convert("RGB").getcolors(maxcolors=1 << 20) or []) > 50


def test_table1_has_ours_beside_the_papers_for_every_cell(reproduced):
    out, res = reproduced
    with (out / "table1.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * len(TABLE1_KEYS)
    for r in rows:
        paper = PAPER_TABLE1[r["method"]][r["metric"]]
        assert r["paper"] == ("N/A" if paper is None else str(paper))
        ours = float(r["ours"])
        if paper is not None and math.isfinite(ours):
            assert float(r["rel_diff"]) == pytest.approx((ours - paper) / paper)
    md = (out / "table1.md").read_text()
    assert md.count("| proposed |") == len(TABLE1_KEYS)


def test_table2_is_the_rig_models_cells_beside_the_experiments(reproduced):
    out, res = reproduced
    with (out / "table2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    # Both readings of the paper's gains, each with every cell.
    assert [r["gain_units"] for r in rows] == ["N m"] * (3 * len(TABLE1_KEYS)) + ["V"] * (
        3 * len(TABLE1_KEYS)
    )
    runs = {"N m": (res["rig_results"], "rig"), "V": (res["rig_volts_results"], "rig_volts")}
    for r in rows:
        paper = PAPER_TABLE2[r["method"]][r["metric"]]
        assert r["paper"] == ("N/A" if paper is None else str(paper))
        # Our cell is the metric of that reading's preset's own run.
        results, family = runs[r["gain_units"]]
        ours = results[r["method"]].metrics()[r["metric"]]
        assert float(r["ours"]) == pytest.approx(ours, nan_ok=True)
        assert results[r["method"]].scenario.name == f"{family}-{r['method']}"
    md = (out / "table2.md").read_text()
    assert "## Gains in N m" in md and "## Gains in V" in md
    assert md.count("| pid |") == 2 * len(TABLE1_KEYS)


def test_effects_switch_off_one_stage_each(reproduced):
    out, res = reproduced
    with (out / "table2_effects.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * len(RIG_EFFECTS) * len(TABLE1_KEYS)
    # Switching off the dead zone is a real change of the run.
    pid = [r for r in rows if r["method"] == "pid" and r["effect"] == "dead_zone"]
    assert any(float(r["change"]) != 0 for r in pid)
    for r in rows:
        full = res["rig_results"][r["method"]].metrics()[r["metric"]]
        assert float(r["full"]) == pytest.approx(full, nan_ok=True)


def test_cli_help_and_simulate(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        cli_main(["--help"])
    assert e.value.code == 0
    assert "reproduce" in capsys.readouterr().out
    sc = fq.scenarios.paper("pid").replace(t_end=0.5, dt=1e-4)
    sc.save(tmp_path / "pid.toml")
    rc = cli_main(["simulate", str(tmp_path / "pid.toml"), "--out", str(tmp_path / "r.npz"),
                   "--plot", str(tmp_path / "r.png")])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert "settling_time_s" in text
    with np.load(tmp_path / "r.npz") as data:
        np.testing.assert_allclose(data["theta"], fq.simulate(sc).theta, rtol=0, atol=0)
    assert (tmp_path / "r.png").stat().st_size > 0


def test_cli_reports_bad_input_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("n_nodes = 2\n")
    proc = subprocess.run([sys.executable, "-m", "flexquant.cli", "simulate", str(bad)],
                          capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 2
    assert "n_nodes" in proc.stderr and "Traceback" not in proc.stderr


def test_reproduce_names_the_file_it_could_not_write(tmp_path, capsys, monkeypatch):
    import flexquant.reproduce as rp
    from flexquant.files import atomic_write

    def full(out, **kw):
        # The disk fills while a figure is written: write() names no file.
        Path(out).mkdir()
        with atomic_write(Path(out) / "fig3.png"):
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(rp, "reproduce", full)
    rc = cli_main(["reproduce", "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 3 and len(err.strip().splitlines()) == 1, err
    assert str(tmp_path / "out" / "fig3.png") in err and "no space left on device" in err
