"""Sweeps of the two-link arm, as of the single link: a row is its sample's
own run, bitwise, whatever the threads, the executor or the file; the
options that are the single link's only are refused by name."""

from __future__ import annotations

import subprocess
import sys

import flexquant as fq
import numpy as np
import pandas as pd
import pytest
from clusters import local_cluster
from flexquant.errors import InvalidParameterError
from flexquant.sweeps import SweepSpec
from flexquant.sweeps.execute import ARM_METRICS

SPACE = {"joints.1.controller.kp": [0.5, 2.0], "elbow_mass": ("uniform", 0.5, 1.5)}


def arm() -> fq.TwoLinkScenario:
    return fq.scenarios.two_link("pid").replace(t_end=1.0)


def same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    cols = [c for c in a.columns if a[c].dtype.kind == "f"]
    return list(a.columns) == list(b.columns) and all(
        np.array_equal(a[c].to_numpy(), b[c].to_numpy(), equal_nan=True) for c in cols
    )


def test_a_row_is_its_samples_own_run():
    df = fq.sweep(arm(), SPACE, n=3, seed=4, progress=False)
    assert len(df) == 6 and (df["status"] == "ok").all()
    assert list(df.columns[3 : 3 + len(ARM_METRICS)]) == list(ARM_METRICS)
    row = df.iloc[4]
    sc = arm().set("joints.1.controller.kp", row["joints.1.controller.kp"])
    res = sc.replace(elbow_mass=row["elbow_mass"]).simulate()
    for j in (1, 2):
        m = fq.metrics.step_metrics(
            res.t, res.series(f"theta_{j}"), res.series(f"tip_{j}"), sc.joints[j - 1].theta_d
        )
        for k in fq.metrics.TABLE1_KEYS:
            got, want = row[f"{k}_{j}"], m[k]
            assert got == want or (np.isnan(got) and np.isnan(want)), (k, j, got, want)


def test_threads_chunks_and_dask_give_the_same_rows():
    base = fq.sweep(arm(), SPACE, n=3, seed=4, progress=False)
    assert same(base, fq.sweep(arm(), SPACE, n=3, seed=4, progress=False, threads=1, chunk_size=2))
    with local_cluster(2) as client:
        assert same(base, fq.sweep(arm(), SPACE, n=3, seed=4, progress=False, client=client))


def test_a_sweep_file_streams_to_parquet(tmp_path):
    (tmp_path / "arm.toml").write_text(
        'scenario = "two_link-pid"\nn = 3\nseed = 4\n[overrides]\nt_end = 1.0\n'
        '[space]\n"joints.1.controller.kp" = [0.5, 2.0]\nelbow_mass = ["uniform", 0.5, 1.5]\n'
    )
    spec = SweepSpec.load(tmp_path / "arm.toml")
    assert isinstance(spec.scenario, fq.TwoLinkScenario)
    out = tmp_path / "rows.parquet"
    streamed = spec.run(progress=False, out=out)
    assert same(streamed, fq.sweep(arm(), SPACE, n=3, seed=4, progress=False))
    again = pd.read_parquet(out)
    assert list(again.columns) == list(streamed.columns)
    proc = subprocess.run(
        [sys.executable, "-m", "flexquant.cli", "sweep", str(tmp_path / "arm.toml"),
         "--out", str(tmp_path / "cli.parquet"), "--quiet"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert same(pd.read_parquet(tmp_path / "cli.parquet"), again)


@pytest.mark.parametrize(
    ("option", "name"),
    [
        ({"certify": True}, "certify"),
        ({"engine": "modal"}, "engine"),
    ],  # fmt: skip
)
def test_the_single_links_options_are_refused_by_name(option, name):
    with pytest.raises(InvalidParameterError) as e:
        fq.sweep(arm(), SPACE, n=2, progress=False, **option)
    assert e.value.name == name


def test_a_bad_sample_is_its_row():
    df = fq.sweep(arm(), {"elbow_mass": [1.0, -1.0]}, progress=False)
    assert list(df["status"]) == ["ok", "invalid"]
    assert "elbow_mass" in df["reason"][1]
    assert np.isnan(df["tip_max_m_1"][1])


def test_a_sweeps_figures(tmp_path):
    df = fq.sweep(arm(), SPACE, n=3, seed=4, progress=False)
    paths = fq.plotting.sweep_figures(df, tmp_path)
    names = sorted(p.name for p in paths)
    assert "histograms.png" in names and "robustness_map.png" in names
    assert any("tip_max_m_2" in n for n in names)


def test_each_joints_sensors_get_each_samples_own_noise():
    from flexquant.sweeps.execute import noise_seed

    # The proposed law reads its link's tip, which the noisy gauge gives;
    # without the quantizer, which would hide noise this small.
    gauge = fq.EncoderGauge(gauge_noise=0.01, seed=1)
    sc = fq.scenarios.two_link("proposed").replace(elbow_inertia=5e-3, t_end=0.3)
    joints = tuple(j.replace(quantizer=None, sensors=gauge) for j in sc.joints)
    sc = sc.replace(joints=joints)
    df = fq.sweep(sc, {"joints.1.controller.k1": [0.1, 0.1]}, seed=7, progress=False)
    # Two samples of the same gains differ by their noise alone.
    assert df["tip_steady_m_1"][0] != df["tip_steady_m_1"][1]
    one = sc.set("joints.1.sensors.seed", noise_seed(7, 1, 1))
    one = one.set("joints.2.sensors.seed", noise_seed(7, 1, 2)).simulate()
    m = fq.metrics.step_metrics(one.t, one.theta_2, one.tip_2, sc.joints[1].theta_d)
    assert df["tip_max_m_2"][1] == m["tip_max_m"]


def test_kept_trajectories_are_each_samples_own_run(tmp_path):
    # Each row's arrays are its run's t, joint angles and tips, bitwise; a
    # sample that diverged keeps what it recorded up to its stop; they
    # stream to Parquet and read back; a CSV cannot hold them.
    space = {"joints.1.controller.kp": [0.5, 2.0, 4e4]}
    df = fq.sweep(arm(), space, progress=False, keep_trajectory=True)
    assert list(df["status"]) == ["ok", "ok", "diverged"]
    res = arm().set("joints.1.controller.kp", 2.0).simulate()
    for name in ("t", "theta_1", "tip_1", "theta_2", "tip_2"):
        assert np.array_equal(df[name][1], res.series(name) if name != "t" else res.t), name
    stop = df["t_diverged"][2]
    assert 0 < len(df["t"][2]) < len(df["t"][1]) and df["t"][2][-1] <= stop
    out = tmp_path / "rows.parquet"
    streamed = fq.sweep(arm(), space, progress=False, keep_trajectory=True, out=out)
    again = pd.read_parquet(out)
    assert np.array_equal(np.asarray(again["tip_2"][0]), streamed["tip_2"][0])
    with pytest.raises(InvalidParameterError, match="theta_1"):
        fq.sweeps.save_frame(df, tmp_path / "rows.csv")
