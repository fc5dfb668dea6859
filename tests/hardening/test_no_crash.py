"""Inputs that once killed the interpreter (a stack overflow in the expression
compiler, an allocation of the grid before its size was checked, a panic on a
capacity overflow) now give a named error. Each attack runs in a child process
under a memory limit, so that a crash fails its test instead of the suite."""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import flexquant as fq
import pytest

ENV = {**os.environ, "PYTHONPATH": str(Path(fq.__file__).resolve().parents[1])}
# A sweep worker thread's stack is 2 MiB; the laws below overflowed it, or the
# main thread's 8 MiB, before the depth limit.
MEMORY = 4 << 30
DEPTH = fq._core.MAX_EXPRESSION_DEPTH


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def _child(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args] if args else [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
        preexec_fn=_limit,
    )


def _raises(expr: str, error: str, name: str) -> None:
    """`expr` (Python, with fq imported) raises `error` whose .name is `name`."""
    code = f"""
        import flexquant as fq
        try:
            {expr}
        except fq.errors.{error} as e:
            print("NAME", e.name)
            print("MSG", e)
        else:
            print("NO ERROR")
        """
    out = _child(code)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-1500:]}"
    assert f"NAME {name}" in out.stdout, out.stdout[-1500:]


DEEP = {
    "parentheses": '"(" * 8000 + "theta" + ")" * 8000',
    "calls": '"abs(" * 8000 + "theta" + ")" * 8000',
    "signs": '"-" * 20000 + "theta"',
    "flat sum": '" + ".join(["theta"] * 100000)',
}


@pytest.mark.parametrize("law", list(DEEP.values()), ids=list(DEEP))
def test_a_deep_expression_law_is_refused_by_name(law):
    _raises(
        f"fq.simulate(fq.scenarios.paper('none').replace(t_end=0.01, "
        f"controller=fq.ExpressionController({law})))",
        "InvalidParameterError",
        "controller.command",
    )


def test_a_chain_of_definitions_and_a_deep_state_rate_are_refused_by_name():
    defs = "{**{f'x{k}': f'x{k - 1} + 1' for k in range(1, 10000)}, 'x0': 'theta'}"
    _raises(
        "fq.simulate(fq.Scenario(t_end=0.01, "
        f"controller=fq.ExpressionController('x9999', defs={defs})))",
        "InvalidParameterError",
        "controller.defs.x",
    )
    rate = '"-" * 30000 + "theta"'
    _raises(
        "fq.simulate(fq.Scenario(t_end=0.01, "
        f"controller=fq.ExpressionController('x', states={{'x': ({rate}, 0.0)}})))",
        "InvalidParameterError",
        "controller.states.x.rate",
    )


def test_a_deep_law_in_a_sweep_is_refused_before_the_sweep_runs():
    # 1,800 levels: accepted once, it then crashed a sweep's worker thread.
    law = '"abs(" * 1800 + "theta" + ")" * 1800'
    _raises(
        f"fq.sweep(fq.scenarios.paper('none').replace(t_end=0.01, "
        f"controller=fq.ExpressionController({law})), {{'theta_d': [0.1, 0.2]}}, "
        "progress=False)",
        "InvalidParameterError",
        "controller.command",
    )


def test_a_law_at_the_depth_limit_runs_in_a_sweep():
    code = f"""
        import flexquant as fq
        # DEPTH levels: DEPTH - 3 calls, the difference, the product and the sign.
        law = "abs(" * ({DEPTH} - 3) + "theta - theta_d" + ")" * ({DEPTH} - 3)
        sc = fq.scenarios.paper("none").replace(
            t_end=0.05, controller=fq.ExpressionController("-0.01 * " + law))
        df = fq.sweep(sc, {{"theta_d": [0.1, 0.2, 0.3, 0.4]}}, threads=2, progress=False)
        print("STATUS", sorted(set(df["status"])))
        """
    out = _child(code)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-1500:]}"
    assert "STATUS ['ok']" in out.stdout, out.stdout


@pytest.mark.parametrize("n", [10**10, 2**62, 4 * 10**8])
def test_a_huge_grid_is_refused_before_it_is_built(n):
    _raises(f"fq.simulate(n_nodes={n}, t_end=0.01)", "InvalidParameterError", "n_nodes")


def test_a_huge_grid_as_a_sweep_axis_is_a_row_not_a_crash():
    code = """
        import flexquant as fq
        sc = fq.scenarios.paper("pid").replace(t_end=0.01)
        try:
            df = fq.sweep(sc, {"n_nodes": [16, 10**10]}, progress=False)
            print("STATUS", list(df["status"]))
        except fq.errors.InvalidParameterError as e:
            print("NAME", e.name)
        """
    out = _child(code)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-1500:]}"
    assert "STATUS ['ok', 'invalid']" in out.stdout or "NAME n_nodes" in out.stdout, out.stdout


def test_the_cli_names_a_huge_grid_and_a_deep_law(tmp_path):
    big = tmp_path / "big.toml"
    big.write_text("n_nodes = 10000000000\nt_end = 0.01\n")
    deep = tmp_path / "deep.toml"
    law = "(" * 8000 + "theta" + ")" * 8000
    deep.write_text(f't_end = 0.01\n[controller]\nkind = "expression"\ncommand = "{law}"\n')
    for path, name in ((big, "n_nodes"), (deep, "controller.command")):
        out = _child(
            "", "-m", "flexquant.cli", "simulate", str(path), "--out", str(tmp_path / "r.npz")
        )
        assert out.returncode not in (0, -6, -11, 134, 139), out.returncode
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and name in lines[0] and "Traceback" not in out.stderr, out.stderr


def test_kept_trajectories_beyond_memory_are_refused_up_front():
    # 200,000 runs of 5,001 instants kept: about 48 GB, refused under a 4 GiB limit before
    # any run (it grew until an allocation aborted the process, every row lost).
    code = """
        import flexquant as fq
        sc = fq.scenarios.paper("pid")
        try:
            fq.sweep(sc, {"controller.kp": ("uniform", 10.0, 30.0)}, n=200_000,
                     keep_trajectory=True, progress=False)
        except fq.errors.OutOfMemoryError as e:
            print("REFUSED", e.what, e.bytes_needed > e.bytes_limit)
        """
    out = _child(code)
    assert out.returncode == 0, f"exit {out.returncode}: {out.stderr[-1500:]}"
    assert "REFUSED kept trajectories True" in out.stdout, out.stdout


def test_the_cli_sweep_of_a_deep_law_leaves_no_file(tmp_path):
    # It crashed in a worker thread and left a 0-byte temporary file, every row lost.
    law = "abs(" * 1800 + "theta" + ")" * 1800
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(
        f'n = 2\n[scenario]\nt_end = 0.05\n[scenario.controller]\nkind = "expression"\n'
        f'command = "{law}"\n[space]\n"theta_d" = [0.1, 0.2]\n'
    )
    out = _child("", "-m", "flexquant.cli", "sweep", str(cfg), "--out", str(tmp_path / "r.parquet"))
    assert out.returncode == 2, (out.returncode, out.stderr[-500:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "controller.command" in lines[0] and "nests deeper" in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.toml"]
