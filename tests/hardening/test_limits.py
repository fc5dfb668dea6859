"""Limits of one run: an output too large for the memory is an error, not an
abort; a horizon whose step count overflows is refused, not run empty; Ctrl-C
stops a run on the largest grid promptly."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import flexquant as fq
import pytest
from flexquant import _core
from flexquant.errors import InvalidParameterError
from interrupt import interrupt_after_cpu

ROOT = Path(__file__).resolve().parents[2]

# The child's address space is capped, so that the oversized allocation fails
# on any machine (whatever its memory and overcommit policy) and a run that
# wrongly started would not go on for hours.
LIMIT_AS = textwrap.dedent(
    """
    import resource
    resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))
    """
)


def run_child(code: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", LIMIT_AS + textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def test_an_output_too_large_for_the_memory_is_an_error_not_an_abort():
    # Was "memory allocation of 399999999616 bytes failed" and SIGABRT.
    child = run_child(
        """
        import flexquant as fq
        sc = fq.scenarios.paper("pid").replace(t_end=1e8, max_output_bytes=2**62)
        try:
            fq.simulate(sc)
        except fq.errors.OutputTooLargeError as e:
            print(type(e).__name__, isinstance(e, MemoryError),
                  isinstance(e, fq.errors.FlexquantError), e.bytes_needed, e.what)
            print(e)
        else:
            print("ran")
        """
    )
    assert child.returncode == 0, child.stderr
    first, message = child.stdout.splitlines()[:2]
    name, is_memory, is_root, needed, *what = first.split()
    assert (name, is_memory, is_root) == ("OutOfMemoryError", "True", "True")
    assert int(needed) > 10**11
    assert " ".join(what) == "the recorded output"
    assert f"could not allocate {needed} bytes for the recorded output" in message
    assert "raise the stride" in message


def test_a_batch_sample_too_large_for_the_memory_is_its_own_invalid_row():
    child = run_child(
        """
        import flexquant as fq
        from flexquant import _core
        sc = fq.scenarios.paper("pid").replace(t_end=1.0)
        huge = sc.replace(t_end=1e8, max_output_bytes=2**62)
        configs = [c.to_core() for c in (sc, huge, sc.replace(theta_d=0.2), huge, sc)]
        for r in _core.simulate_batch(configs, threads=2):
            print(r["index"], r["status"], r["settling_time_s"], "|", r["reason"])
        """
    )
    assert child.returncode == 0, child.stderr
    rows = [line.split(" ", 3) for line in child.stdout.splitlines()]
    assert [(int(i), s) for i, s, *_ in rows] == [
        (0, "ok"),
        (1, "invalid"),
        (2, "ok"),
        (3, "invalid"),
        (4, "ok"),
    ]
    for _, status, settling, reason in rows:
        if status == "ok":
            assert math.isfinite(float(settling))
        else:
            assert "could not allocate" in reason and "raise the stride" in reason
    # The healthy samples are what they are alone.
    alone = _core.simulate_batch([fq.scenarios.paper("pid").replace(t_end=1.0).to_core()])
    assert float(rows[0][2]) == alone[0]["settling_time_s"]


@pytest.mark.parametrize(
    ("t_end", "dt", "needs"),
    [
        (1e308, None, "more than 1e308"),
        (10.0, 5e-324, "more than 1e308"),
        (1e13, None, "5.000e15"),
    ],
)
def test_a_horizon_of_too_many_steps_is_refused_not_run_empty(t_end, dt, needs):
    # t_end = 1e308 and dt = 5e-324 ran no step and returned success.
    sc = fq.scenarios.paper("pid").replace(t_end=t_end)
    if dt is not None:
        sc = sc.replace(dt=dt)
    with pytest.raises(InvalidParameterError) as e:
        fq.simulate(sc)
    assert e.value.name == "t_end"
    assert f"needs {needs} steps of dt = " in str(e.value)
    assert str(e.value).endswith("; at most 1e12")


def test_a_step_too_long_for_the_exponential_scheme_is_told_a_finite_bound():
    sc = fq.scenarios.paper("pid").replace(scheme="exponential")
    bounds = []
    for dt in (1e308, 1e3):
        with pytest.raises(InvalidParameterError) as e:
            fq.simulate(sc.replace(dt=dt, t_end=dt))
        assert e.value.name == "dt"
        m = re.search(r"use dt below (\S+) s$", str(e.value))
        assert m, str(e.value)  # was "use dt below NaN s" for dt = 1e308
        bounds.append(float(m.group(1)))
    assert math.isfinite(bounds[0]) and bounds[0] > 0
    assert bounds[0] == pytest.approx(bounds[1], rel=1e-12)


@pytest.mark.slow
def test_ctrl_c_stops_a_run_on_the_largest_grid_promptly():
    """SIGINT during a run on 1e6 intervals (a tenth of a second per step, and
    a second of set-up) raises KeyboardInterrupt within half a second. It took
    35 s when the hook was polled every 512 steps whatever the grid."""
    if not os.path.exists("/proc/self/stat"):
        pytest.skip("needs /proc to follow the child's progress")
    assert _core.MAX_NODES == 1_000_000
    code = textwrap.dedent(
        """
        import sys, time, flexquant as fq
        sc = fq.scenarios.paper("pid").replace(
            scheme="implicit", n_nodes=1_000_000, dt=1e-4, t_end=1.0, stride=100,
            store_profile=False)
        print("ready", flush=True)
        try:
            fq.simulate(sc)
        except KeyboardInterrupt as e:
            print("interrupted", time.perf_counter(), getattr(e, "partial", None) is not None,
                  flush=True)
            sys.exit(0)
        print("finished", flush=True)
        sys.exit(1)
        """
    )

    with subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=ROOT
    ) as proc:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        # Past the set-up (about 1 s of CPU) and well inside the stepping
        # (some 1000 s), whatever the machine's load.
        sent = interrupt_after_cpu(proc, 4.0)
        line = proc.stdout.readline().split()
        proc.wait(timeout=20)
    assert line and line[0] == "interrupted", line
    assert proc.returncode == 0
    latency = float(line[1]) - sent
    print(f"latency {latency:.3f} s")
    assert latency < 0.5, f"KeyboardInterrupt after {latency:.3f} s"
    assert line[2] == "True"
