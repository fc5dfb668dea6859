"""A result handed on: xarray, files by extension, notebook views, the
animation, the regulation metrics and the scenario file layout."""

from __future__ import annotations

import tomllib

import flexquant as fq
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import xarray as xr
from flexquant.animation import frame_indices
from flexquant.cli import main as cli_main
from flexquant.errors import InvalidParameterError
from PIL import Image


@pytest.fixture(scope="module")
def run():
    return fq.simulate(fq.scenarios.paper("proposed").replace(t_end=1.0))


def test_to_xarray_has_time_and_node_coordinates_units_and_the_scenario(run):
    ds = run.to_xarray()
    assert ds["alpha"].dims == ("t", "z")
    np.testing.assert_array_equal(ds["alpha"].to_numpy(), run.alpha)
    np.testing.assert_array_equal(ds["t"].to_numpy(), run.t)
    np.testing.assert_array_equal(ds["z"].to_numpy(), run.z)
    for s in run.signals:
        if s.shape == "scalar" and s.name != "t":
            assert ds[s.name].dims == ("t",)
            assert ds[s.name].attrs["units"] == s.unit
            np.testing.assert_array_equal(ds[s.name].to_numpy(), getattr(run, s.name))
    for s in run.declared:  # the law's outputs, each a variable of its own
        assert ds[s.name].dims == ("t",) and ds[s.name].attrs["units"] == s.unit
        np.testing.assert_array_equal(ds[s.name].to_numpy(), run.outputs[s.name])
    assert {s.name for s in run.declared} == {"u_a", "e1_hat", "I_hat", "r_hat", "T_hat"}
    assert ds["t"].attrs["units"] == "s" and ds["z"].attrs["units"] == "m"
    back = fq.Scenario.from_dict(tomllib.loads(ds.attrs["scenario_toml"]))
    assert back == run.scenario


@pytest.mark.parametrize("ext", list(fq.io.RESULTS))
def test_every_file_format_round_trips(run, tmp_path, ext):
    path = run.save(tmp_path / f"r{ext}")
    assert path.is_file()
    if ext == ".npz":
        with np.load(path) as d:
            np.testing.assert_array_equal(d["theta"], run.theta)
            np.testing.assert_array_equal(d["alpha"], run.alpha)
            for name, values in run.outputs.items():
                np.testing.assert_array_equal(d[name], values)
            text = str(d["scenario_toml"])
    elif ext == ".nc":
        with xr.open_dataset(path, engine="scipy") as ds:
            np.testing.assert_array_equal(ds["alpha"].to_numpy(), run.alpha)
            np.testing.assert_array_equal(ds["tau"].to_numpy(), run.tau)
            assert ds["theta"].attrs["units"] == "rad"
            text = ds.attrs["scenario_toml"]
    else:
        assert ext in (".csv", ".parquet"), f"{ext}: add its check here"
        df = pd.read_csv(path, index_col="t") if ext == ".csv" else pd.read_parquet(path)
        expected = run.to_pandas()
        assert list(df.columns) == list(expected.columns)
        np.testing.assert_allclose(df.to_numpy(), expected.to_numpy(), rtol=1e-15, atol=0)
        np.testing.assert_allclose(df.index.to_numpy(), run.t, rtol=1e-15, atol=0)
        if ext == ".csv":
            return
        import json

        meta = json.loads(pq.read_schema(path).metadata[b"flexquant.result"])
        assert meta["units"]["tip"] == "m"
        text = meta["scenario_toml"]
    assert fq.Scenario.from_dict(tomllib.loads(text)) == run.scenario


def test_an_unknown_extension_is_refused_before_the_run(tmp_path, capsys):
    sc = fq.scenarios.paper("pid").replace(t_end=0.2)
    sc.save(tmp_path / "s.toml")
    for option, name in (("--out", "r.txt"), ("--animate", "r.png")):
        rc = cli_main(["simulate", str(tmp_path / "s.toml"), option, str(tmp_path / name)])
        err = capsys.readouterr()
        assert rc == 2
        assert option in err.err and "steps" not in err.out  # refused before it ran
    with pytest.raises(InvalidParameterError, match=r"\.npz, \.nc, \.csv, \.parquet"):
        fq.simulate(sc).save(tmp_path / "r.xlsx")


def test_simulate_out_writes_each_format_it_names(tmp_path, capsys):
    sc = fq.scenarios.paper("pid").replace(t_end=0.2)
    sc.save(tmp_path / "s.toml")
    ref = fq.simulate(sc)
    for ext in (".csv", ".nc"):
        assert (
            cli_main(["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / f"o{ext}")])
            == 0
        )
    assert "wrote" in capsys.readouterr().out
    np.testing.assert_allclose(pd.read_csv(tmp_path / "o.csv")["theta"], ref.theta, rtol=1e-15)
    with xr.open_dataset(tmp_path / "o.nc", engine="scipy") as ds:
        np.testing.assert_array_equal(ds["theta"].to_numpy(), ref.theta)


def test_the_result_repr_is_short_and_the_html_view_a_table(run):
    text = repr(run)
    assert len(text) < 200 and "paper-proposed" in text and "ProposedController" in text
    html = run._repr_html_()
    assert html.startswith("<table>") and "paper-proposed" in html and "array(" not in html


def test_scenario_and_report_views(run):
    sc = run.scenario
    assert len(repr(sc)) < 300 and "paper-proposed" in repr(sc)
    html = sc._repr_html_()
    assert "<table>" in html and "controller.k_theta" in html
    rep = fq.stability.check(sc)
    assert len(repr(rep)) < 300 and ("certified" in repr(rep))
    html = rep._repr_html_()
    assert "<table>" in html and "zeta_1" in html


def test_animation_is_a_gif_of_bounded_frames(run, tmp_path):
    path = run.animate(tmp_path / "a.gif", max_frames=12)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 12
        im.seek(11)
        assert len(np.unique(np.asarray(im.convert("RGB")).reshape(-1, 3), axis=0)) > 4
    idx = frame_indices(np.linspace(0, 1000, 10**6), fps=25, speed=1, max_frames=300)
    assert len(idx) == 300 and idx[0] == 0 and idx[-1] == 10**6 - 1
    no_profile = fq.simulate(run.scenario.replace(store_profile=False, t_end=0.1))
    with pytest.raises(InvalidParameterError, match="store_profile"):
        no_profile.animate(tmp_path / "b.gif")
    assert not (tmp_path / "b.gif").exists()


def test_regulation_metrics_are_relative_to_the_initial_error():
    # PID to theta_d = 0 from theta(0) = 0.26 mirrors the step from 0 to 0.26.
    base = fq.scenarios.paper("pid").replace(t_end=3.0, initial=fq.PolynomialState(alpha=()),
                                             disturbance=fq.NoDisturbance())  # fmt: skip
    step = fq.simulate(base).metrics()
    reg = fq.simulate(base.replace(theta_d=0.0, initial=fq.PolynomialState(
        alpha=(), theta=base.theta_d))).metrics()  # fmt: skip
    assert np.isfinite(reg["settling_time_s"]) and reg["settling_time_s"] > 0
    # The dead zone and quantizer are odd functions: the two runs mirror each other.
    np.testing.assert_allclose(reg["settling_time_s"], step["settling_time_s"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(reg["overshoot_pct"], step["overshoot_pct"], rtol=1e-6, atol=1e-9)


def test_simulate_prints_the_tip_metrics_of_a_regulation_run(tmp_path, capsys):
    fq.scenarios.paper("none").replace(t_end=0.5, theta_d=0.0).save(tmp_path / "r.toml")
    assert cli_main(["simulate", str(tmp_path / "r.toml")]) == 0
    out = capsys.readouterr().out
    assert "tip_max_m" in out and "no step" in out


def test_a_scenario_file_has_a_version_units_and_removed_stages_written():
    sc = fq.scenarios.paper("pid").replace(quantizer=None)
    text = sc.to_toml()
    table = tomllib.loads(text)
    assert table["schema_version"] == fq.config.SCHEMA_VERSION
    assert table["quantizer"] == "none"
    assert "# Bending stiffness EI [N m^2]." in text
    assert fq.Scenario.from_dict(table) == sc
    assert fq.Scenario.from_dict({"theta_d_deg": 15}).theta_d == pytest.approx(np.pi / 12, 1e-15)


@pytest.mark.parametrize(
    "table, name",
    [
        ({"schema_version": 99}, "schema_version"),
        ({"theta_d_deg": 15, "theta_d": 0.2}, "theta_d_deg"),
        ({"theta_d_deg": "15"}, "theta_d_deg"),
        ({"quantizer": "off"}, "quantizer"),
        ({"drive": "none"}, "drive"),
    ],
)
def test_bad_scenario_file_entries_are_named(table, name):
    with pytest.raises(InvalidParameterError) as e:
        fq.Scenario.from_dict(table)
    assert e.value.name == name


def test_simulate_animate_writes_a_gif(tmp_path, capsys):
    fq.scenarios.paper("pid").replace(t_end=0.3).save(tmp_path / "s.toml")
    gif = tmp_path / "link.gif"
    assert cli_main(["simulate", str(tmp_path / "s.toml"), "--animate", str(gif)]) == 0
    assert f"wrote {gif}" in capsys.readouterr().out
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames > 1
