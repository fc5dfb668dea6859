"""Cost of a run with a LinearController against the built-in PID, side by
side in one process (best of 15 alternating runs of each).

Laws: the paper's PID; the same PID as a linear law (one state, the
integral); the same gains as a static law (no integral); the two-state LQR
law of examples/lqr_design.py. Scenarios: the paper's PID preset
(exponential scheme, dt = 2 ms, 5,000 steps) and the same at dt = 1e-4 s
with the trapezoidal rule (100,000 steps).

Run:  python benches/linear_controller.py
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import flexquant as fq
import numpy as np


def _example_design():  # type: ignore[no-untyped-def]
    path = Path(__file__).resolve().parents[1] / "examples" / "lqr_design.py"
    spec = importlib.util.spec_from_file_location("lqr_design", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.design


def main() -> None:
    pid = fq.scenarios.paper("pid")
    c = pid.controller
    assert isinstance(c, fq.PIDController)
    names = ["theta", "theta_d", "theta_dot"]
    pid_linear = fq.LinearController.from_system(
        ([[0.0]], [[1.0, -1.0, 0.0]], [[-c.ki]], [[-c.kp, c.kp, -c.kd]]), inputs=names
    )
    gain = fq.LinearController.gain([-c.kp, c.kp, -c.kd], names)
    lqr, _ = _example_design()(pid)
    for label, base in (
        ("preset, exponential, dt = 2 ms", pid),
        ("trapezoidal, dt = 1e-4 s", pid.replace(scheme="implicit", dt=1e-4, stride=100)),
    ):
        cases = {
            "PID": base,
            "linear PID (1 state)": base.replace(controller=pid_linear),
            "static gain": base.replace(controller=gain),
            "LQR law (2 states)": base.replace(controller=lqr),
        }
        best = dict.fromkeys(cases, np.inf)
        for _ in range(15):
            for name, sc in cases.items():
                t = time.perf_counter()
                fq.simulate(sc)
                best[name] = min(best[name], time.perf_counter() - t)
        print(label)
        for name, v in best.items():
            print(f"  {name:22s} {1e3 * v:8.2f} ms  ({v / best['PID']:.2f} x PID)")


if __name__ == "__main__":
    main()
