"""The sweep engines (``fq.sweep(engine=...)``): the modal engine's rows
against the single runs (the stated bound), their independence of chunking,
threads and dask, the fallback to the dense path, and the sample dicts built
from the base scenario's (``sweeps.execute.Template``) against the full build."""

from __future__ import annotations

import flexquant as fq
import numpy as np
import pandas as pd
import pytest
from flexquant import sweeps as sw
from flexquant.errors import InvalidParameterError
from flexquant.schema import set_paths


def _proposed(t_end: float = 2.0) -> fq.Scenario:
    return fq.scenarios.paper("proposed").replace(t_end=t_end)


def _space(sc: fq.Scenario, plant: bool = False) -> dict[str, object]:
    k, kt = sc.controller.k, sc.controller.k_theta
    space: dict[str, object] = {
        "controller.k": ("uniform", 0.8 * k, 1.2 * k),
        "controller.k_theta": ("uniform", 0.8 * kt, 1.2 * kt),
    }
    if plant:
        space["plant.EI"] = ("uniform", 0.9 * sc.plant.EI, 1.1 * sc.plant.EI)
        space["plant.rho"] = ("uniform", 0.9 * sc.plant.rho, 1.1 * sc.plant.rho)
    return space


def _sample(sc: fq.Scenario, row: pd.Series, paths: list[str]) -> fq.Scenario:
    for p in paths:
        sc = sc.set(p, float(row[p]))
    return sc


@pytest.mark.parametrize("plant", [False, True])
def test_modal_rows_follow_the_single_runs_within_the_stated_bound(plant):
    sc = _proposed()
    space = _space(sc, plant)
    df = fq.sweep(sc, space, n=3, seed=5, engine="modal", keep_trajectory=True, progress=False)
    dense = fq.sweep(sc, space, n=3, seed=5, keep_trajectory=True, progress=False)
    assert (df["status"] == "ok").all()
    for i in range(len(df)):
        res = fq.simulate(_sample(sc, df.iloc[i], list(space)))
        # The dense engine's row is the single run, bit for bit.
        np.testing.assert_array_equal(dense["tip"].iloc[i], res.tip)
        tip = np.asarray(df["tip"].iloc[i])
        scale = np.max(np.abs(res.tip))
        # The modal engine's: within 1e-5 of max |tip| (measured 2.5e-6 to
        # 7.7e-6 over 10 s), and not the same numbers.
        assert np.max(np.abs(tip - res.tip)) < 1e-5 * scale
        assert not np.array_equal(tip, res.tip)
        np.testing.assert_allclose(df["theta"].iloc[i], res.theta, rtol=0, atol=1e-6)


def test_modal_frames_do_not_depend_on_chunks_or_threads():
    sc = _proposed(1.0)
    space = _space(sc, plant=True)
    a = fq.sweep(sc, space, n=7, seed=2, engine="modal", threads=2, progress=False)
    b = fq.sweep(sc, space, n=7, seed=2, engine="modal", threads=1, chunk_size=3, progress=False)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert a.attrs["engine"] == "modal"


def test_the_rig_sweeps_on_the_modal_engine():
    # The rig's sampled loop (sensors, quantizer, DAC, dead zone, motor): the
    # motor's damping in the basis, each 1 ms hold one step. Its rows follow
    # the dense ones (measured over 2 s on these samples: 1e-6 of the metrics
    # and below), do not depend on chunks or threads, and with the gauge's
    # noise on an axis each sample draws its own noise, the same on both
    # engines.
    sc = fq.scenarios.rig("pid").replace(t_end=2.0)
    space = {
        "controller.kp": ("uniform", 0.8 * sc.controller.kp, 1.2 * sc.controller.kp),
        "sensors.gauge_noise": ("uniform", 0.0, 0.02),
    }
    modal = fq.sweep(sc, space, n=4, seed=3, engine="modal", threads=2, progress=False)
    again = fq.sweep(
        sc, space, n=4, seed=3, engine="modal", threads=1, chunk_size=3, progress=False
    )
    dense = fq.sweep(sc, space, n=4, seed=3, progress=False)
    pd.testing.assert_frame_equal(modal, again, check_exact=True)
    assert (modal["status"] == "ok").all() and (dense["status"] == "ok").all()
    for m in ("overshoot_pct", "steady_state_error_rad", "tip_max_m", "tip_peak_to_peak_m"):
        a, b = modal[m].to_numpy(float), dense[m].to_numpy(float)
        assert np.max(np.abs(a - b)) <= 1e-4 * np.max(np.abs(b)), m
    assert not modal[["tip_max_m"]].equals(dense[["tip_max_m"]])


def test_samples_outside_the_modal_engine_run_the_dense_path():
    # A hub without damping (structural damping acts on the deflection only: the rigid mode
    # is a Jordan block, no eigenbasis) and the trapezoidal rule: the dense path, bit for bit.
    # A digital loop (ts set) is no longer one of them: it runs on the modal engine.
    sc = fq.scenarios.paper("pid").replace(t_end=0.3, dt=1e-3, ts=1e-3)
    sc = sc.set("plant.damping", "structural")
    space = {"controller.kp": [10.0, 1e9], "scheme": ["exponential", "implicit"]}
    modal = fq.sweep(sc, space, engine="modal", progress=False)
    dense = fq.sweep(sc, space, progress=False)
    modal.attrs.clear()
    dense.attrs.clear()
    pd.testing.assert_frame_equal(modal, dense, check_exact=True)
    assert set(modal["status"]) >= {"ok"}


@pytest.mark.parametrize("engine", ["fast", "", 1, None])
def test_an_unknown_engine_is_refused_naming_it(engine):
    with pytest.raises(InvalidParameterError, match="engine") as e:
        fq.sweep(_proposed(0.1), _space(_proposed()), n=1, engine=engine, progress=False)
    assert e.value.name == "engine"
    assert "'dense'" in str(e.value) and "'modal'" in str(e.value)
    with pytest.raises(InvalidParameterError, match="dense"):
        fq._core.simulate_batch([], engine="fast")


@pytest.mark.parametrize(
    "space",
    [
        {"controller.k": ("uniform", 5.0, 15.0), "plant.EI": [0.1, 0.2]},
        {"controller.mu.3": ("uniform", 0.1, 0.3), "dead_zone.l1": [0.1, 0.25]},
        {"disturbance.amplitudes.1": [0.5, 1.0], "theta_d": ("normal", 0.2, 0.05)},
        {"stride": [1, 3], "t_end": [0.2, 0.3]},
    ],
)
def test_sample_dicts_from_the_template_are_the_full_builds(space):
    sc = _proposed(0.3)
    random = any(isinstance(v, tuple) for v in space.values())
    design = sw.space.Design(sw.parse_space(space, sc), 4 if random else None, 3, "random")
    tpl = sw.execute.Template(sc, [a.path for a in design.axes])
    assert tpl.base is not None
    built = [tpl.build(design.values(i)) for i in range(design.size)]
    full = [set_paths(sc, design.values(i)).to_core() for i in range(design.size)]
    assert built == full
    # And the base is left as it was.
    assert tpl.base == sc.to_core()


def test_the_template_steps_aside_where_the_grid_or_a_kind_changes():
    sc = _proposed(0.3)
    for paths in (["n_nodes"], ["plant.L"], ["controller.kind"], ["quantizer"], ["nope.x"]):
        assert sw.execute.Template(sc, paths).base is None, paths


def test_the_cli_takes_the_engine_from_the_sweep_config(tmp_path, capsys):
    from flexquant.cli import main as cli_main

    cfg = tmp_path / "sweep.toml"
    out = tmp_path / "r.parquet"
    body = (
        'scenario = "paper-proposed"\nn = 2\nseed = 4\nengine = "{}"\n'
        "[overrides]\nt_end = 0.2\n"
        '[space]\n"controller.k" = ["uniform", 8, 12]\n'
    )
    cfg.write_text(body.format("modal"))
    assert cli_main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert "ok 2" in capsys.readouterr().out
    df = sw.load_parquet(out)
    ref = fq.sweep(
        fq.scenarios.paper("proposed").replace(t_end=0.2),
        {"controller.k": ("uniform", 8, 12)},
        n=2,
        seed=4,
        engine="modal",
        progress=False,
    )
    pd.testing.assert_frame_equal(df, ref, check_exact=True)
    cfg.write_text(body.format("fast"))
    assert cli_main(["sweep", str(cfg), "--out", str(out), "--quiet"]) == 2
    assert "engine" in capsys.readouterr().err
