"""A control law written in Python, run through the paper's actuator chain.

The law is a PD on the hub angle plus a tip-deflection feedback, with its own
state (a filtered tip rate). It is called once per control update, so such a
run is slower than a built-in controller; use a control period Ts > dt to cut
the number of calls.

Run:  python examples/custom_controller.py
"""

from __future__ import annotations

import flexquant as fq


class TipDampedPD:
    # kt < 0 moves the hub with the tip, which damps the first mode; |kt| much above
    # 0.3 destabilises the higher modes through the 1 kHz sampling and the finite difference.
    def __init__(self, kp: float = 20.0, kd: float = 5.0, kt: float = -0.3) -> None:
        self.kp, self.kd, self.kt = kp, kd, kt
        self.reset()

    def reset(self) -> None:
        self.prev_tip: float | None = None

    def __call__(self, m: fq.Measurement) -> float:
        tip_rate = 0.0 if self.prev_tip is None else (m.tip - self.prev_tip) / m.ts
        self.prev_tip = m.tip
        return -self.kp * (m.theta - m.theta_d) - self.kd * m.theta_dot - self.kt * tip_rate


def main() -> None:
    law = TipDampedPD()
    sc = fq.scenarios.paper("pid").replace(
        controller=fq.PythonController(law, reset=law.reset), dt=1e-4, ts=1e-3
    )
    custom = fq.simulate(sc)
    pid = fq.simulate(fq.scenarios.paper("pid").replace(dt=1e-4, ts=1e-3))
    for name, res in (("custom", custom), ("PID", pid)):
        m = res.metrics()
        print(f"{name:>6}: settling {m['settling_time_s']:.3f} s, "
              f"steady tip {m['tip_steady_m']:.4f} m, {res.n_updates} control updates")  # fmt: skip


if __name__ == "__main__":
    main()
