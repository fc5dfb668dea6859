"""The command line's failures, as a user meets them (a subprocess): one line
on stderr, ``flexquant: error: ...``, never a traceback (unless --debug), and
the exit code of the failure's kind (cli module docstring, docs/user_guide/results.md)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import flexquant as fq
import pytest
from flexquant import scenarios
from flexquant import sweeps as sw

ROOT = Path(__file__).resolve().parents[2]
# Children import the flexquant this process imported (an editable tree or
# the installed package, whichever the test run uses).
ENV = {**os.environ, "PYTHONPATH": str(Path(fq.__file__).resolve().parents[1])}

OK_SWEEP = (
    'scenario = "paper-pid"\n[overrides]\nt_end = 0.1\n[space]\n"controller.kp" = [10.0, 20.0]\n'
)


def cli(*args: str, cwd: Path, limit_bytes: int | None = None) -> subprocess.CompletedProcess[str]:
    preexec = None
    if limit_bytes is not None:
        import resource

        def preexec() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return subprocess.run(
        [sys.executable, "-m", "flexquant.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=ENV,
        timeout=120,
        preexec_fn=preexec,
    )


def one_line_error(proc: subprocess.CompletedProcess[str], code: int, *needles: str) -> str:
    err = proc.stderr
    assert proc.returncode == code, (proc.returncode, err)
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexquant: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture
def files(tmp_path: Path) -> Path:
    scenarios.paper("pid").replace(t_end=0.1).save(tmp_path / "ok.toml")
    (tmp_path / "malformed.toml").write_text("kp = [\n")
    (tmp_path / "dup.toml").write_text('name = "a"\nname = "b"\n')
    (tmp_path / "bin.toml").write_bytes(bytes(range(256)))
    (tmp_path / "u16.toml").write_bytes('name = "x"\n'.encode("utf-16"))
    (tmp_path / "empty.toml").write_text("")
    (tmp_path / "unrelated.toml").write_text('title = "hello"\n[owner]\nx = 1\n')
    (tmp_path / "sweep.toml").write_text(OK_SWEEP)
    (tmp_path / "a_folder").mkdir()
    return tmp_path


@pytest.mark.parametrize(
    ("name", "needle"),
    [
        ("malformed.toml", "not valid TOML"),
        ("dup.toml", "not valid TOML"),
        ("bin.toml", "not UTF-8"),
        ("u16.toml", "not UTF-8"),
        ("empty.toml", "empty"),
        ("a_folder", "is a directory"),
        ("missing.toml", "neither a scenario file nor a preset"),
        ("rig-pdi", "rig-METHOD"),
        ("unrelated.toml", "`title`"),
    ],
)
def test_simulate_refuses_bad_input_files(files, name, needle):
    one_line_error(cli("simulate", name, cwd=files), 2, name, needle)


def test_simulate_runs_a_rig_preset_by_name(tmp_path):
    r = cli("simulate", "rig-pid", "--t-end", "0.05", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "rig-pid" in r.stdout


@pytest.mark.parametrize(
    ("config", "args", "needles"),
    [
        ('scenario = "paper-pid"\nspace = 5\nn = 2\n', [], ["`space`"]),
        (
            'scenario = "paper-pid"\noverrides = "x"\n[space]\n"controller.kp" = [1.0]\n',
            [],
            ["`overrides`"],
        ),
        (
            'scenario = "unrelated.toml"\n[space]\n"controller.kp" = [1.0]\n',
            [],
            ["`scenario`", "unrelated.toml", "not a valid scenario file"],
        ),
        ("", [], ["empty"]),
        ('[scenario]\n[space]\n"controller.kp" = [1.0]\n', [], ["`scenario`", "empty"]),
        (OK_SWEEP, ["--threads", "0"], ["--threads", ">= 1"]),
        (OK_SWEEP, ["--chunk-size", "0"], ["--chunk-size", ">= 1"]),
        (OK_SWEEP, ["--workers", "-1"], ["--workers", ">= 1"]),
        (OK_SWEEP, ["--workers", "0"], ["--workers", ">= 1"]),
        (OK_SWEEP, ["--scheduler", "garbage"], ["--scheduler", "garbage"]),
        ('settle_band = "0.1"\n' + OK_SWEEP, [], ["`settle_band`", "must be a number"]),
    ],
)
def test_sweep_refuses_bad_configs_and_options(files, config, args, needles):
    (files / "s.toml").write_text(config)
    proc = cli("sweep", "s.toml", "--out", "r.parquet", "--quiet", *args, cwd=files)
    one_line_error(proc, 2, *needles)
    assert not (files / "r.parquet").exists()


def test_unreachable_scheduler_fails_fast_in_one_line(files):
    start = time.monotonic()
    proc = cli(
        "sweep", "sweep.toml", "--out", "r.parquet", "--quiet",
        "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1", cwd=files,
    )  # fmt: skip
    assert time.monotonic() - start < 15
    one_line_error(proc, 5, "cannot reach the dask scheduler", "tcp://127.0.0.1:1")


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["simulate", "ok.toml", "--out", "a_folder"], ["--out", "a_folder", "folder"]),
        (["simulate", "ok.toml", "--out", "nowhere/x.npz"], ["does not exist"]),
        (["simulate", "ok.toml", "--plot", "out.xyz"], ["--plot", "png"]),
        (["sweep", "sweep.toml", "--out", "a_folder", "--quiet"], ["--out", "folder"]),
        (["reproduce", "--out", "ok.toml", "--quiet"], ["--out", "existing file"]),
        (["bogus"], ["invalid choice"]),
        (["simulate"], ["required"]),
        (["simulate", "ok.toml", "--t-end", "x"], ["--t-end"]),
    ],
)
def test_bad_outputs_and_usage_are_input_errors(files, args, needles):
    one_line_error(cli(*args, cwd=files), 2, *needles)
    assert not (files / "out.xyz").exists()


def test_out_names_the_file_it_writes(files):
    proc = cli("simulate", "ok.toml", "--out", "traj", cwd=files)
    assert proc.returncode == 0, proc.stderr
    assert "wrote traj.npz" in proc.stdout
    assert (files / "traj.npz").is_file() and not (files / "traj").exists()


def test_a_diverging_run_is_a_run_failure(files):
    sc = scenarios.paper("pid").replace(t_end=0.5, dt=1e-4, ts=1e-4, stride=100)
    sc.set("controller.kp", 1e7).save(files / "div.toml")
    one_line_error(cli("simulate", "div.toml", cwd=files), 4, "diverged")


def test_debug_adds_the_traceback(files):
    proc = cli("--debug", "simulate", "a_folder", cwd=files)
    assert proc.returncode == 2 and "Traceback" in proc.stderr
    assert proc.stderr.splitlines()[-1].startswith("flexquant: error: cannot read")
    proc = cli("simulate", "a_folder", "--debug", cwd=files)
    assert proc.returncode == 2 and "Traceback" in proc.stderr


def test_a_failed_write_is_an_output_error_and_keeps_the_old_file(files):
    (files / "x.npz").write_bytes(b"old")
    proc = cli("simulate", "ok.toml", "--out", "x.npz", cwd=files, limit_bytes=1024)
    one_line_error(proc, 3, "cannot write", "x.npz")
    assert (files / "x.npz").read_bytes() == b"old"
    df = fq.sweep(scenarios.paper("pid").replace(t_end=0.05), {"controller.kp": [1.0]})
    sw.save_parquet(df, files / "r.parquet")
    before = (files / "r.parquet").read_bytes()
    proc = cli("sweep", "sweep.toml", "--out", "r.parquet", "--quiet", cwd=files, limit_bytes=1024)
    one_line_error(proc, 3, "cannot write", "r.parquet")
    assert (files / "r.parquet").read_bytes() == before
    assert sorted(p.name for p in files.iterdir() if p.name.startswith(".")) == []


def _cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
def test_an_interrupted_sweep_writes_what_finished_and_exits_130(tmp_path):
    if not os.path.exists("/proc/self/stat"):
        pytest.skip("needs /proc to follow the child's progress")
    (tmp_path / "long.toml").write_text(
        'scenario = "paper-pid"\nn = 4000\n[overrides]\ndt = 1e-4\nt_end = 2.0\n'
        '[space]\n"controller.kp" = ["uniform", 15, 25]\n'
    )

    cmd = [sys.executable, "-m", "flexquant.cli", "sweep", "long.toml", "--out", "r.parquet",
           "--quiet", "--chunk-size", "4000"]  # fmt: skip
    with subprocess.Popen(
        cmd, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as p:
        # Interrupted after 6 CPU seconds: the imports and the 4000 samples'
        # set-up take about 1.5 (3 was once too few beside other builds, and
        # no row had finished); the whole sweep takes about 80.
        deadline = time.monotonic() + 60
        while _cpu_seconds(p.pid) < 6.0 and time.monotonic() < deadline:
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
    proc = subprocess.CompletedProcess(cmd, p.returncode, out, err)
    one_line_error(proc, 130, "interrupted", "of 4000 samples", "r.parquet")
    df = sw.load_parquet(tmp_path / "r.parquet")
    assert df.attrs["interrupted"] is True
    assert 0 < len(df) < 4000 and (df["status"] == "ok").all()


def test_an_interrupted_simulate_exits_130_in_one_line(tmp_path):
    if not os.path.exists("/proc/self/stat"):
        pytest.skip("needs /proc to follow the child's progress")
    sc = scenarios.paper("pid").replace(t_end=2000.0, dt=1e-4, stride=1000)  # ~30 s of work
    sc.save(tmp_path / "long.toml")
    cmd = [sys.executable, "-m", "flexquant.cli", "simulate", "long.toml"]
    with subprocess.Popen(
        cmd, cwd=tmp_path, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    ) as p:
        deadline = time.monotonic() + 60
        while _cpu_seconds(p.pid) < 2.0 and time.monotonic() < deadline:  # started running
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    one_line_error(subprocess.CompletedProcess(cmd, p.returncode, out, err), 130, "interrupted")
