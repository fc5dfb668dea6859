"""examples/lqr_design.py runs end to end (on a small sweep) and its LQR
row of Table I is a settled closed loop."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("control")

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "lqr_design.py"


@pytest.mark.slow
def test_lqr_example_runs_and_its_law_settles():
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--n", "20"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=True,
    ).stdout
    assert "| metric | LQR (reduced model) | PID | proposed |" in out
    row = next(line for line in out.splitlines() if line.startswith("| settling_time_s |"))
    lqr_settling = float(row.split("|")[2])
    assert 0 < lqr_settling < 10  # settles within the paper's horizon
    assert "LQR: 20/20 ok" in out
