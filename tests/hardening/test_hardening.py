"""Regression tests of the Python API's guarantees (docs/user_guide/errors.md):
errors stay FlexquantErrors, a controller's reset() error
surfaces, sweeps neither lose nor mislabel rows and refuse an oversized
design up front, and files are written atomically."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import flexquant as fq
import numpy as np
import pytest
from flexquant import errors, scenarios
from flexquant import sweeps as sw
from flexquant.files import atomic_write, read_toml, save_figure

ROOT = Path(__file__).resolve().parents[2]
# Children import the flexquant this process imported (an editable tree or
# the installed package, whichever the test run uses).
ENV = {**os.environ, "PYTHONPATH": str(Path(fq.__file__).resolve().parents[1])}


def _pid(t_end: float = 0.1) -> fq.Scenario:
    return scenarios.paper("pid").replace(t_end=t_end)


# ------------------------------------------- errors stay FlexquantErrors (5)


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: _pid().replace(plant=None), "plant"),
        (lambda: _pid().replace(quantizer="hysteresis"), "quantizer"),
        (lambda: _pid().replace(initial=None), "initial"),
        (lambda: fq.InitialState(theta="x"), "initial.theta"),
        (lambda: fq.InitialState(theta=[1.0]), "initial.theta"),
        (lambda: fq.SineDisturbance(amplitudes=None), "disturbance.amplitudes"),
        (
            lambda: fq.sweep(_pid(), {"controller.kp": [1.0]}, settle_band="0.1", progress=False),
            "settle_band",
        ),
        (
            lambda: fq.sweep(
                _pid(), {"controller.kp": [1.0]}, steady_window_s=None, progress=False
            ),
            "steady_window_s",
        ),
        (
            lambda: fq.sweep(
                _pid(), {"controller.kp": [1.0]}, keep_trajectory="no", progress=False
            ),
            "keep_trajectory",
        ),
        (lambda: fq.sweep(_pid(), {"controller.kp": [1.0]}, threads=True), "threads"),
        (
            lambda: fq.sweep(_pid(), {"controller.kp": [1.0]}, client="garbage", progress=False),
            "client",
        ),
        (lambda: fq.simulate(_pid(0.02)).metrics(settle_band="0.1"), "settle_band"),
        (lambda: fq.simulate(_pid(0.02)).metrics(steady_window_s=None), "steady_window_s"),
        (lambda: fq.simulate(_pid(0.02)).metrics(settle_band=True), "settle_band"),
    ],
)
def test_bad_values_raise_invalid_parameter_naming_them(build, name):
    with pytest.raises(fq.InvalidParameterError) as ei:
        build()
    assert ei.value.name == name


# -------------------------------------------------- PythonController.reset (4)


def test_an_exception_in_reset_reaches_the_caller_unchanged():
    calls = []

    class Boom(Exception):
        pass

    def reset() -> None:
        raise Boom("reset failed")

    ctl = fq.PythonController(lambda m: calls.append(m) or 0.0, reset=reset)
    with pytest.raises(Boom, match="reset failed"):
        fq.simulate(_pid(0.01), controller=ctl)
    assert calls == []  # the run did not start


def test_reset_runs_once_before_each_run_and_a_non_callable_is_refused():
    n = {"reset": 0}

    def reset() -> None:
        n["reset"] += 1

    ctl = fq.PythonController(lambda m: 0.0, reset=reset)
    fq.simulate(_pid(0.01), controller=ctl)
    fq.simulate(_pid(0.01), controller=ctl)
    assert n["reset"] == 2
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.PythonController(lambda m: 0.0, reset=5)
    assert ei.value.name == "controller.reset"


# ------------------------------------------------------ sweep size check (1)


@pytest.mark.parametrize("method", ["random", "lhs"])
def test_an_oversized_sweep_is_refused_before_any_bookkeeping(monkeypatch, method):
    def boom(*a, **k):
        raise AssertionError("ran")

    monkeypatch.setattr(sw.execute, "run_batch", boom)
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(_pid(), {"controller.kp": ("uniform", 1, 2)}, n=10**9, method=method)
    assert ei.value.name == "n"
    assert str(sw.MAX_SAMPLES) in str(ei.value) and "memory" in str(ei.value)
    # a grid product is counted without being built
    space = {"controller.kp": list(range(1, 1001)), "controller.kd": list(range(1, 1001))}
    with pytest.raises(fq.InvalidParameterError, match="1000 x 1000"):
        fq.sweep(_pid(), {**space, "controller.ki": [1.0, 2.0]}, progress=False)


# ------------------------------------------------------ sweep rows (6)


def test_aliased_axes_are_refused():
    sc = _pid()
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(
            sc,
            {"disturbance.amplitudes.1": [0.1], "disturbance.amplitudes.01": [0.2]},
            progress=False,
        )
    assert ei.value.name == "disturbance.amplitudes.01"
    assert "disturbance.amplitudes.1" in str(ei.value)
    # a whole sequence after one of its elements would overwrite it
    with pytest.raises(fq.InvalidParameterError, match="list `disturbance.amplitudes` first"):
        fq.sweep(
            sc,
            {"disturbance.amplitudes.1": [0.1], "disturbance.amplitudes": [[0.2, 0.2, 0.2]]},
            progress=False,
        )
    with pytest.raises(fq.InvalidParameterError) as ei:
        fq.sweep(sc, {"controller.kp": [1.0], "controller.kind": ["pid"]}, progress=False)
    assert ei.value.name == "controller.kind"
    # the other order runs as reported
    df = fq.sweep(sc, {"controller.kind": ["pid"], "controller.kp": [3.0]}, progress=False)
    assert list(df["status"]) == ["ok"] and df["controller.kp"][0] == 3.0


def test_ctrl_c_keeps_the_chunks_samples_refused_in_python(monkeypatch):
    real = sw.execute.run_batch

    def interrupted(configs, *args, **kwargs):
        out = real(configs, *args, **kwargs)
        for r in out[1:]:
            r.update(sw.execute.nan_result("cancelled", "interrupted"))
        exc = KeyboardInterrupt()
        exc.partial = out
        raise exc

    monkeypatch.setattr(sw.execute, "run_batch", interrupted)
    # A profile function giving 17 values on 8 intervals is refused when the
    # sample's config is built, in Python (Scenario.to_core evaluates it)
    sc = _pid().replace(initial=fq.NodalState(alpha=lambda z: np.zeros(17)))
    space = {"n_nodes": [16, 8], "controller.kp": ("uniform", 10.0, 30.0)}
    with pytest.warns(RuntimeWarning, match="interrupted"):
        df = fq.sweep(sc, space, n=2, chunk_size=4, progress=False)
    assert df.attrs["interrupted"] is True
    # sample 0 ran, 1 was cancelled, 2 and 3 (n_nodes = 8) were refused in Python
    assert list(df["sample"]) == [0, 2, 3]
    assert list(df["status"]) == ["ok", "invalid", "invalid"]
    assert list(df["n_nodes"]) == [16, 8, 8]
    assert "initial.alpha" in df["reason"][1]


def test_ctrl_c_in_the_certificate_pass_keeps_every_finished_row(monkeypatch):
    import flexquant.stability as stability

    real = stability.certifiable
    calls = {"n": 0}

    def interrupted(sc):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(sc)

    monkeypatch.setattr(stability, "certifiable", interrupted)
    sc = scenarios.paper("proposed").replace(t_end=0.05)
    with pytest.warns(RuntimeWarning, match="interrupted"):
        df = fq.sweep(sc, {"controller.k": [10.0, 12.0, 14.0]}, certify=True, progress=False)
    assert df.attrs["interrupted"] is True
    assert list(df["sample"]) == [0, 1, 2] and (df["status"] == "ok").all()
    assert list(df["certify_limit"][1:]) == ["not computed: interrupted"] * 2
    assert not df["certified"][1:].any() and np.isnan(df["certify_margin"][1:]).all()
    assert df["certify_limit"][0] != "not computed: interrupted"


# ---------------------------------------------------- atomic writes (7)


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / "f.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write(b"new, half")
        raise RuntimeError("failed while writing")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]  # no temporary left
    with atomic_write(target) as fh:
        fh.write(b"new")
    assert target.read_text() == "new"
    with pytest.raises(IsADirectoryError):
        with atomic_write(tmp_path):
            pass


def test_a_symlink_is_refused_and_its_target_left_alone(tmp_path):
    # A link may point at a file the user never named: it is not written through.
    real = tmp_path / "real.toml"
    real.write_text("old")
    (tmp_path / "link.toml").symlink_to(real)
    with pytest.raises(FileExistsError, match="symbolic link"):
        _pid().save(tmp_path / "link.toml")
    assert real.read_text() == "old" and (tmp_path / "link.toml").is_symlink()


def test_a_pipe_or_a_device_is_not_replaced(tmp_path):
    fifo = tmp_path / "x.npz"
    os.mkfifo(fifo)
    res = fq.simulate(_pid(0.01))
    with pytest.raises(FileExistsError, match="not a regular file"):
        res.save(fifo)
    assert fifo.is_fifo()
    # A link to a device (here /dev/null) is refused as a link, before anything is written.
    link = tmp_path / "null.npz"
    link.symlink_to("/dev/null")
    with pytest.raises(FileExistsError, match="symbolic link"):
        res.save(link)
    assert Path("/dev/null").is_char_device()


def test_the_cli_refuses_an_out_that_is_a_link_in_one_line(tmp_path):
    real = tmp_path / "real.npz"
    real.write_bytes(b"previous")
    (tmp_path / "link.npz").symlink_to(real)
    cfg = tmp_path / "s.toml"
    _pid(0.01).save(cfg)
    out = subprocess.run(
        [sys.executable, "-m", "flexquant.cli", "simulate", str(cfg),
         "--out", str(tmp_path / "link.npz")],
        capture_output=True, text=True, env=ENV, timeout=120,
    )  # fmt: skip
    assert out.returncode != 0 and "Traceback" not in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "symbolic link" in out.stderr
    assert real.read_bytes() == b"previous"


def test_kept_rows_never_go_to_a_shared_folder_nor_through_a_link(tmp_path, monkeypatch):
    # Rows that cannot be written beside their output go to the current folder, as Parquet;
    # a link planted at the recovery name is not written through.
    df = sw.sweep(_pid(0.05), {"controller.kp": [10.0, 20.0]}, progress=False)
    out = tmp_path / "a" / "rows.csv"
    out.parent.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("mine")
    (out.parent / "rows.csv.rows.parquet").symlink_to(victim)
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    kept = sw.keep_rows(df, out)
    assert kept == here / "rows.csv.rows.parquet" and victim.read_text() == "mine"
    back = sw.load_parquet(kept)
    assert list(back["controller.kp"]) == [10.0, 20.0] and set(back["status"]) == {"ok"}


def test_a_new_file_gets_the_umask_mode_and_an_old_one_keeps_its_mode(tmp_path):
    mask = os.umask(0o022)
    try:
        _pid().save(tmp_path / "a.toml")
        assert (tmp_path / "a.toml").stat().st_mode & 0o777 == 0o644
        os.chmod(tmp_path / "a.toml", 0o600)
        _pid().save(tmp_path / "a.toml")
        assert (tmp_path / "a.toml").stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(mask)


def _limited(code: str) -> subprocess.CompletedProcess[str]:
    """Runs ``code`` with a 1 KiB file size limit (ulimit -f 1)."""
    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))

    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=ENV,
        preexec_fn=limit,
        timeout=120,
    )


def test_save_under_a_file_size_limit_keeps_the_previous_scenario(tmp_path):
    path = tmp_path / "sc.toml"
    small = fq.Scenario(t_end=0.5)
    small.save(path)
    before = path.read_bytes()
    big = 'fq.scenarios.paper("pid").replace(name="x" * 3000)'  # > 1 KiB of TOML
    proc = _limited(
        f"""
        import flexquant as fq
        try:
            {big}.save({str(path)!r})
        except OSError as e:
            print("OSError", e.errno)
        """
    )
    assert proc.stdout.startswith("OSError"), proc.stdout + proc.stderr
    assert path.read_bytes() == before
    assert fq.Scenario.load(path) == small
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]


def test_parquet_rewrite_failure_keeps_the_previous_results(tmp_path, monkeypatch):
    import pyarrow.parquet as pq

    df = fq.sweep(_pid(0.05), {"controller.kp": [1.0, 2.0]}, progress=False)
    path = tmp_path / "r.parquet"
    sw.save_parquet(df, path)
    before = path.read_bytes()

    def failing(table, where, **kwargs):
        where.write(b"PAR1 partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pq, "write_table", failing)
    with pytest.raises(OSError, match="No space"):
        sw.save_parquet(df.iloc[:1], path)
    assert path.read_bytes() == before
    assert len(sw.load_parquet(path)) == 2


def test_empty_and_unreadable_toml_are_refused(tmp_path):
    for text in (b"", b"\n# only a comment\n"):
        (tmp_path / "e.toml").write_bytes(text)
        with pytest.raises(errors.ConfigFileError, match="empty"):
            fq.Scenario.load(tmp_path / "e.toml")
    (tmp_path / "u.toml").write_bytes('name = "x"\n'.encode("utf-16"))
    with pytest.raises(errors.ConfigFileError, match="UTF-8"):
        read_toml(tmp_path / "u.toml")
    (tmp_path / "d.toml").write_text('name = "a"\nname = "b"\n')
    with pytest.raises(errors.ConfigFileError, match="not valid TOML"):
        fq.Scenario.load(tmp_path / "d.toml")
    assert issubclass(errors.ConfigFileError, errors.FlexquantError)


def test_save_figure_checks_the_suffix_and_writes_atomically(tmp_path):
    import matplotlib.pyplot as plt

    fig = plt.figure()
    with pytest.raises(fq.InvalidParameterError, match="png"):
        save_figure(fig, tmp_path / "f.xyz")
    assert list(tmp_path.iterdir()) == []
    save_figure(fig, tmp_path / "f.pdf")
    assert (tmp_path / "f.pdf").read_bytes().startswith(b"%PDF")


def test_a_streamed_sweep_returns_its_own_rows_when_another_writer_replaces_the_file(
    tmp_path, monkeypatch
):
    # Two sweeps writing one path: the frame returned was read back from the path after the
    # rename, so it could be the other sweep's rows. It is read from this sweep's own file.
    from flexquant import files

    out = tmp_path / "r.parquet"
    other = sw.sweep(_pid(0.05), {"controller.kp": [1.0]}, progress=False)
    real = files.AtomicFile.commit
    raced = []

    def commit_then_overwritten(self, to=None):
        where = real(self, to)
        if where == out and not raced:
            raced.append(True)
            sw.save_parquet(other, out)  # the other writer, just after our rename
        return where

    monkeypatch.setattr(files.AtomicFile, "commit", commit_then_overwritten)
    df = sw.sweep(_pid(0.05), {"controller.kp": [10.0, 20.0, 30.0]}, progress=False, out=out)
    assert list(df["controller.kp"]) == [10.0, 20.0, 30.0]
    assert list(sw.load_parquet(out)["controller.kp"]) == [1.0]


def test_a_python_law_with_the_wrong_arguments_is_refused_when_built():
    with pytest.raises(errors.InvalidParameterError, match=r"must take the arguments \(m\)") as e:
        fq.PythonController(lambda: 0.0)
    assert e.value.name == "controller.law"
    with pytest.raises(errors.InvalidParameterError, match=r"\(m, x\)") as e:
        fq.PythonController(lambda m: 0.0, states={"x": 0.0}, rates=lambda m, x: [0.0])
    assert e.value.name == "controller.law"
    with pytest.raises(errors.InvalidParameterError, match="no argument") as e:
        fq.PythonController(lambda m: 0.0, reset=lambda x: None)
    assert e.value.name == "controller.reset"


def test_a_deeply_nested_toml_file_is_one_named_error(tmp_path):
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(errors.ConfigFileError, match="too deeply"):
        read_toml(deep)


def test_an_unknown_distribution_names_the_nearest_one():
    with pytest.raises(errors.InvalidParameterError, match="did you mean 'uniform'"):
        fq.sweep(_pid(0.01), {"theta_d": ("unifrom", 0.1, 0.2)}, n=1, progress=False)


def test_parameter_errors_are_built_by_the_one_helper():
    # errors.invalid words a parameter error as the core does; a module that
    # built its own could drift from that wording (and from .name/.value).
    pkg = Path(fq.__file__).parent
    own = [
        f"{p.relative_to(pkg)}:{i}"
        for p in sorted(pkg.rglob("*.py"))
        if p.name != "errors.py"
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if "InvalidParameterError(" in line
    ]
    assert own == [], own
