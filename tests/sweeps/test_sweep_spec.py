"""A sweep as a spec (`SweepSpec`: one validation for the API and the sweep
file) and its one runner over any `concurrent.futures.Executor`."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses

import flexquant as fq
import numpy as np
import pandas as pd
import pytest
from flexquant import scenarios
from flexquant import sweeps as sw


def _pid(t_end: float = 0.3) -> fq.Scenario:
    return scenarios.paper("pid").replace(t_end=t_end, dt=1e-4, ts=1e-4, stride=100)


SPACE = {"controller.kp": ("uniform", 10.0, 30.0), "controller.kd": [3.0, 5.0]}


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_a_sweep_file_is_the_spec_of_the_api(tmp_path):
    (tmp_path / "base.toml").write_text(_pid().to_toml())
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        'scenario = "base.toml"\nn = 3\nseed = 7\nengine = "modal"\nchunk_size = 2\n'
        '[overrides]\nt_end = 0.2\n[space]\n"controller.kp" = ["uniform", 10.0, 30.0]\n'
        '"controller.kd" = [3.0, 5.0]\n'
    )
    spec = sw.SweepSpec.load(cfg)
    assert spec == sw.SweepSpec(_pid(0.2), SPACE, n=3, seed=7, engine="modal", chunk_size=2)
    assert spec.design.size == 6
    df = spec.run(progress=False)
    _same(df, fq.sweep(_pid(0.2), SPACE, n=3, seed=7, engine="modal", chunk_size=2,
                       progress=False))  # fmt: skip


def test_the_spec_refuses_an_unknown_key_naming_the_known_ones():
    with pytest.raises(fq.InvalidParameterError) as ei:
        sw.SweepSpec.from_dict({"scenario": "paper-pid", "sead": 3})
    assert ei.value.name == "sead"
    known = {f.name for f in dataclasses.fields(sw.SweepSpec) if f.init} | {"overrides"}
    for key in known:
        assert key in str(ei.value)
    assert "design" not in str(ei.value)


@pytest.mark.parametrize(
    ("changes", "name"),
    [
        ({"n": 0}, "n"),
        ({"seed": -1}, "seed"),
        ({"method": "sobol"}, "method"),
        ({"engine": "fast"}, "engine"),
        ({"chunk_size": 0}, "chunk_size"),
        ({"threads": 0}, "threads"),
        ({"certify": "yes"}, "certify"),
        ({"certify": True}, "certify"),  # the PID is not the proposed law
        ({"settle_band": float("nan")}, "settle_band"),
        ({"space": {"controller.kpp": [1.0]}}, "controller.kpp"),
    ],
)
def test_a_spec_is_checked_when_built(changes, name):
    good = sw.SweepSpec(_pid(), SPACE, n=2)
    with pytest.raises(fq.InvalidParameterError) as ei:
        dataclasses.replace(good, **changes)
    assert ei.value.name == name


def test_the_api_and_the_file_refuse_the_same_value_the_same_way():
    with pytest.raises(fq.InvalidParameterError) as api:
        fq.sweep(_pid(), SPACE, n=2, engine="fast", progress=False)
    with pytest.raises(fq.InvalidParameterError) as file:
        sw.SweepSpec.from_dict({"scenario": "paper-pid", "n": 2, "engine": "fast"})
    assert str(api.value) == str(file.value)


@pytest.mark.parametrize("kind", ["threads", "processes"])
def test_a_users_executor_gives_the_rows_of_the_sweep_in_this_process(kind):
    ref = fq.sweep(_pid(), SPACE, n=3, seed=2, chunk_size=2, progress=False)
    pool = cf.ThreadPoolExecutor(2) if kind == "threads" else cf.ProcessPoolExecutor(2)
    with pool:
        df = fq.sweep(_pid(), SPACE, n=3, seed=2, chunk_size=2, progress=False, executor=pool)
    _same(df, ref)


class _FailsSecond(cf.Executor):
    """Runs tasks here, but the second one fails as a lost worker would."""

    def __init__(self) -> None:
        self.calls = 0

    def submit(self, fn, /, *args, **kwargs):
        self.calls += 1
        fut: cf.Future = cf.Future()
        if self.calls == 2:
            fut.set_exception(OSError("worker lost"))
        else:
            fut.set_result(fn(*args, **kwargs))
        return fut


def test_a_task_that_fails_elsewhere_is_its_samples_status():
    ref = fq.sweep(_pid(), SPACE, n=2, chunk_size=1, progress=False)
    df = fq.sweep(_pid(), SPACE, n=2, chunk_size=1, progress=False, executor=_FailsSecond())
    assert list(df["status"]) == ["ok", "failed", "ok", "ok"]
    assert "worker lost" in df["reason"][1]
    keep = df["sample"] != 1
    _same(df[keep].reset_index(drop=True), ref[keep].reset_index(drop=True))


def test_one_place_to_run_at_most():
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(_pid(), SPACE, n=2, progress=False, client="tcp://x:1",
                 executor=cf.ThreadPoolExecutor(1))  # fmt: skip
    assert ei.value.name == "executor" and "client" in str(ei.value)
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(_pid(), SPACE, n=2, progress=False, executor="pool")
    assert ei.value.name == "executor"


def test_a_python_law_gets_each_samples_own_sensor_noise():
    """As the core's laws do: sample i's noise seed is noise_seed(seed, i),
    so its row is the single run with that seed."""
    base = scenarios.rig("pid").replace(t_end=0.05)
    law = base.controller
    noisy = base.replace(sensors=dataclasses.replace(base.sensors, gauge_noise=0.05, seed=1))

    def pd_law(m):
        return -law.kp * (m.theta - m.theta_d) - law.kd * m.theta_dot

    sc = noisy.replace(controller=fq.PythonController(pd_law))
    space = {"theta_d": [noisy.theta_d]}  # one grid point, n replicates
    df = fq.sweep(sc, space, n=3, seed=5, progress=False, keep_trajectory=True)
    tips = []
    for i in range(3):
        one = fq.simulate(sc.set("sensors.seed", sw.noise_seed(5, i)))
        np.testing.assert_array_equal(df["tip"][i], one.tip)
        tips.append(one.tip_measured)
    assert not np.array_equal(tips[0], tips[1])


def test_kept_trajectories_are_not_written_to_csv(tmp_path, capsys):
    from flexquant.cli import main as cli_main

    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        'scenario = "paper-pid"\nn = 2\nkeep_trajectory = true\n[overrides]\nt_end = 0.2\n'
        '[space]\n"controller.kp" = ["uniform", 10.0, 30.0]\n'
    )
    assert cli_main(["sweep", str(cfg), "--out", str(tmp_path / "r.csv"), "--quiet"]) == 2
    assert ".parquet" in capsys.readouterr().err
    assert not (tmp_path / "r.csv").exists()  # refused before any run
    df = sw.SweepSpec.load(cfg).run(progress=False)
    with pytest.raises(fq.InvalidParameterError) as ei:
        sw.save_frame(df, tmp_path / "r.csv")
    assert "tip" in str(ei.value)
    sw.save_frame(df, tmp_path / "r.parquet")
    back = sw.load_frame(tmp_path / "r.parquet")
    np.testing.assert_array_equal(back["tip"][1], df["tip"][1])


class _Never(cf.Executor):
    """Takes every task and never runs one: a cluster whose workers are gone."""

    def submit(self, fn, /, *args, **kwargs):
        return cf.Future()


def test_a_runner_that_can_no_longer_run_anything_fails_the_rest_instead_of_waiting(monkeypatch):
    from flexquant.sweeps import execute

    monkeypatch.setattr(execute, "POLL_S", 0.01)
    spec = sw.SweepSpec(_pid(), SPACE, n=3, chunk_size=2)
    settings = execute.Settings(spec.settle_band, spec.steady_window_s, False, "dense")
    tasks = execute.Tasks(spec.scenario, spec.design, settings, 1, shipped=True)
    rows: dict = {}
    asked = []

    def stalled():
        asked.append(1)
        return "no worker" if len(asked) > 2 else None

    chunks = [range(s, min(s + 2, 6)) for s in range(0, 6, 2)]
    done = execute.run(tasks, chunks, _Never(), 2, lambda p, r: rows.update(r), stalled)
    assert done is False and sorted(rows) == list(range(6))  # every sample has its row
    assert {r["status"] for r in rows.values()} == {"failed"}
    assert {r["reason"] for r in rows.values()} == {"no worker", "not run: no worker"}
    assert len(asked) == 3


def test_a_dask_cluster_without_workers_is_given_up_after_its_grace(monkeypatch):
    from flexquant.sweeps import spec as spec_module

    class Client:
        n = 1

        def scheduler_info(self, n_workers):
            return {"n_workers": self.n}

    clock = [0.0]
    monkeypatch.setattr("time.monotonic", lambda: clock[0])
    client = Client()
    stalled = spec_module._workerless(client, 30.0)
    assert stalled() is None
    client.n = 0
    clock[0] = 29.0
    assert stalled() is None
    clock[0] = 31.0
    assert "no worker for 30 s" in stalled()
    client.n = 2
    assert stalled() is None


def test_ctrl_c_in_a_python_laws_sweep_keeps_the_rows_that_finished(monkeypatch):
    from flexquant.sweeps import execute

    real = execute._python_sample
    calls = []

    def interrupted_at_the_fifth(*args):
        calls.append(1)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(execute, "_python_sample", interrupted_at_the_fifth)
    law = _pid().controller

    def pd(m):
        return -law.kp * (m.theta - m.theta_d) - law.kd * m.theta_dot

    sc = _pid().replace(controller=fq.PythonController(pd))
    with pytest.warns(RuntimeWarning, match="interrupted"):
        df = fq.sweep(sc, {"theta_d": [0.1, 0.2]}, n=3, chunk_size=3, progress=False)
    # The first chunk's three rows and the second's one before the Ctrl-C.
    assert list(df["sample"]) == [0, 1, 2, 3] and set(df["status"]) == {"ok"}
    assert df.attrs["interrupted"] is True


def test_a_sensors_field_is_set_on_a_scenario_without_sensors():
    sc = fq.scenarios.rig("pid").replace(sensors=None)
    assert sc.set("sensors.gauge_noise", 0.01).sensors == fq.EncoderGauge(gauge_noise=0.01)
