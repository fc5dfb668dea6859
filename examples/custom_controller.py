"""Your own control law, written two ways
======================================

Your own control law, written two ways, run through the paper's actuator chain.

The law is a PD on the hub angle plus a feedback of the tip rate, which the
core measures (``m.tip_dot``; ``fq.MEASURED`` lists every signal), and an
integral of the tracking error as the law's own state. It is written once
in Python (``PythonController``: a pure command of the measurement and the
states, and the states' rates) and once as expressions
(``ExpressionController``, compiled in the core). Both are closed like the
built-in PID (``ts=None``: each step's torque is solved with the state it
produces), so the two agree to rounding; the expression law runs at the
built-in's speed, the Python one a few times slower.

Run: ``python examples/custom_controller.py``
"""

from __future__ import annotations

import time

import flexquant as fq

KP, KI, KD = 20.0, 0.01, 5.0
#: kt < 0 moves the hub with the tip, which damps the first mode.
KT = -0.3


def command(m: fq.Measurement, x: tuple[float]) -> float:
    return -KP * (m.theta - m.theta_d) - KD * m.theta_dot - KI * x[0] - KT * m.tip_dot


def rates(m: fq.Measurement, x: tuple[float]) -> tuple[float]:
    return (m.theta - m.theta_d,)


PYTHON_LAW = fq.PythonController(command, rates=rates, states={"integral": 0.0})

EXPRESSION_LAW = fq.ExpressionController(
    command="-kp*theta_n - kd*theta_dot - ki*integral - kt*tip_dot",
    params={"kp": KP, "ki": KI, "kd": KD, "kt": KT},
    defs={"theta_n": "theta - theta_d"},
    states={"integral": ("theta_n", 0.0)},
)


def main() -> None:
    base = fq.scenarios.paper("pid")
    runs = {
        "PID": base,
        "Python law": base.replace(controller=PYTHON_LAW),
        "expression law": base.replace(controller=EXPRESSION_LAW),
    }
    results = {}
    for name, sc in runs.items():
        t0 = time.perf_counter()
        res = fq.simulate(sc)
        ms = 1e3 * (time.perf_counter() - t0)
        results[name] = res
        m = res.metrics()
        print(f"{name:>15}: settling {m['settling_time_s']:.3f} s, "
              f"steady tip {m['tip_steady_m']:.4f} m, max |tip| {m['tip_max_m']:.4f} m, "
              f"{ms:.1f} ms")  # fmt: skip
    gap = abs(results["Python law"].theta - results["expression law"].theta).max()
    print(f"Python and expression laws apart by {gap:.1e} rad in theta")


if __name__ == "__main__":
    main()
