"""The numbers behind the reproduction notes
=========================================

The numbers behind REPRODUCTION.md: Table I under several readings of the
paper, the dependence of the proposed law on the control period, and the
sliding-surface analysis.

Run: ``python examples/reproduction_analysis.py``   (about two minutes on 2 cores)
"""

from __future__ import annotations

import math

import flexquant as fq
import numpy as np
from flexquant.reproduce import PAPER_TABLE1

KEYS = ("overshoot_pct", "settling_time_s", "steady_state_error_rad", "tip_max_m",
        "tip_peak_to_peak_m", "tip_steady_m")  # fmt: skip


def row(label: str, m: dict[str, float]) -> str:
    return f"| {label} | " + " | ".join(f"{m[k]:.4g}" for k in KEYS) + " |"


def safe_row(label: str, sc: fq.Scenario) -> str:
    try:
        return row(label, fq.simulate(sc).metrics())
    except fq.errors.DivergedError as e:
        return f"| {label} | diverged at t = {e.t:.4f} s |" + " |" * (len(KEYS) - 1)


#: The closest match of examples/reproduction_search.py (seed 1, 160 samples).
SEARCH_BEST = dict(
    quantizer=fq.HysteresisQuantizer(u_min=0.00484, eps=0.441),
    controller=fq.ProposedController(
        mu=(0.0705, 0.0256, 0.998, 1.33, 0.00118, 0.00445, 0.00255, 0.0258), e1_hat0=0.63
    ),
    ts=1e-3,
)


def header(first: str) -> None:
    print(f"| {first} | " + " | ".join(KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))


def paper_row(method: str) -> str:
    p = PAPER_TABLE1[method]
    return "| paper | " + " | ".join("N/A" if p[k] is None else f"{p[k]:.4g}" for k in KEYS) + " |"


def decay_rate(res: fq.SimResult, t0: float = 2.0, t1: float = 8.0) -> float:
    a, b = np.searchsorted(res.t, [t0, t1])
    return -math.log(abs(res.theta_n[b]) / abs(res.theta_n[a])) / (res.t[b] - res.t[a])


def main() -> None:
    print("## Table I under three readings\n")
    for method in ("proposed", "pid", "adaptive"):
        sc = fq.scenarios.paper(method)
        print(f"\n### {method}\n")
        header("reading")
        print(paper_row(method))
        fine = sc.replace(dt=1e-5, stride=100)
        print(safe_row("paper chain, continuous loop (preset)", sc))
        print(safe_row("ideal chain, continuous loop", sc.replace(quantizer=None, dead_zone=None)))
        print(safe_row("paper chain, sampled, Ts = 1e-5", fine.replace(ts=1e-5)))
        print(safe_row("paper chain, sampled, Ts = 1e-3", fine.replace(ts=1e-3)))
        if method == "proposed":
            best = fine.replace(**SEARCH_BEST)
            print(safe_row("search's best, Ts = 1e-3, plant dt = 1e-4", best.replace(dt=1e-4)))
            print(safe_row("search's best, Ts = 1e-3, plant dt = 1e-5", best))

    print("\n## Proposed law: dependence on the control period (plant dt = 1e-5)\n")
    print("| Ts | " + " | ".join(KEYS) + " | theta_n decay rate 2-8 s | switches |")
    print("|---|" + "---|" * (len(KEYS) + 2))
    sc = fq.scenarios.paper("proposed")
    fine = sc.replace(dt=1e-5, stride=100)
    for ts in (1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5, 1e-5):
        try:
            res = fq.simulate(fine.replace(ts=ts))
        except fq.errors.DivergedError as e:
            print(f"| {ts:g} | diverged at t = {e.t:.4f} s |" + " |" * (len(KEYS) + 1))
            continue
        m = res.metrics()
        print(f"| {ts:g} | " + " | ".join(f"{m[k]:.4g}" for k in KEYS)
              + f" | {decay_rate(res):.3f} | {res.n_switches} |")  # fmt: skip

    print("\n## Converged reading: the sliding surface u_a = 0\n")
    for label, s in (("ideal chain", sc.replace(quantizer=None, dead_zone=None)),
                     ("paper chain", sc)):  # fmt: skip
        for dt in (2e-3, 1e-4):
            res = fq.simulate(s.replace(dt=dt, stride=max(1, round(1e-3 / dt))))
            i = res.t > 1.0
            print(f"- {label}, continuous loop, dt = {dt:g}: theta_n decay rate over 2-8 s "
                  f"{decay_rate(res):.4f} 1/s (beta = 0.18); median |u_a| after 1 s "
                  f"{np.median(np.abs(res.u_a[i])):.2e} rad/s; theta_n(10 s) = "
                  f"{res.theta_n[-1]:.4f} rad; max |tip| over 9-10 s "
                  f"{res.metrics()['tip_steady_m']:.4f} m")  # fmt: skip
    print(f"- 2% settling on the surface from theta_n = -15 deg: ln(50)/beta = "
          f"{math.log(50) / 0.18:.1f} s")  # fmt: skip
    print(
        f"- free decay of the tip with the hub slaved: exp(-c/(2 rho) t) over 9.5 s = "
        f"{math.exp(-0.1 * 9.5):.3f}; 0.0878 m times that = {0.0878 * math.exp(-0.95):.4f} m"
    )

    print("\n## Baselines: rigid-body prediction of the slow pole (ideal chain)\n")
    J = fq.PlantParams().rigid_inertia
    for method, slow in (("pid", 20.0 / 5.0), ("adaptive", (1.8 * 0.02 + 4.7) / 1.8)):
        res = fq.simulate(fq.scenarios.paper(method).replace(quantizer=None, dead_zone=None))
        print(f"- {method}: slow pole about {slow:.3f} 1/s (J = {J:.5f} kg m^2), 2% settling "
              f"about ln(50)/{slow:.2f} = {math.log(50) / slow:.3f} s; simulated "
              f"{res.metrics()['settling_time_s']:.3f} s")  # fmt: skip
    print(
        "- with the dead zone the hub stops anywhere the command is inside the band: "
        f"|theta_n| up to l1/kp = {0.2 / 20:.4f} rad (PID), "
        f"l1/(k_theta + k beta) = {0.2 / (4.7 + 1.8 * 0.02):.4f} rad (adaptive)"
    )


if __name__ == "__main__":
    main()
