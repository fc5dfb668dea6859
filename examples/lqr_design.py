"""An LQR design on a reduced model
================================

An LQR design on a reduced model, run on the full PDE through the paper's
quantizer and dead zone, beside PID and the proposed law, then over plant
scatter.

1. The reduced model: ``flexquant.lti`` of the paper's scenario truncated to
   the rigid mode and the first flexible mode, outputs theta, tip and their
   rates.
2. The design (python-control): LQR with integral action on the hub-angle
   error (LQI). The reduced model's outputs theta, tip and their rates are
   its state in other coordinates, so the gain maps onto measured signals;
   the tip rate comes from a low-pass filter. The law (integrator, filter,
   gains: two states) is one ``flexquant.LinearController`` reading theta,
   theta_d, theta_dot and tip; its linear closed loop is checked on the
   reduced and on the full model.
3. Table I: the law, PID and the proposed law on the paper's Section IV
   scenario (16 Hermite elements, the quantizer and dead zone, the
   continuous-time loop closed implicitly).
4. A sweep of ``--n`` samples (default 1000) of plant scatter (EI, rho, I,
   c, T each +-20 %, the dead zone's edges +-50 %) for the law (and with
   ``--pid-scatter`` for PID), in parallel in the core.
5. The cost of a run with the linear law against PID, side by side.

Run: ``python examples/lqr_design.py [--n 1000] [--pid-scatter]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import control
import flexquant as fq
import numpy as np


def design(sc: fq.Scenario) -> tuple[fq.LinearController, fq.LTI]:
    """LQI on the rigid mode and the first flexible mode, its gain mapped to
    measured signals; returns the law and the reduced model."""
    # The reduced model's outputs are its state in other coordinates: theta,
    # tip and their rates determine (eta_0, eta_1, eta_0', eta_1'). No static
    # correction: the design needs y = C x exactly.
    outputs = ["theta", "tip", "theta_dot", "tip_dot"]
    reduced = fq.lti(sc, outputs=outputs, modes=1, static_correction=False)
    model = reduced.select(inputs=["tau"])
    a, b, c = model.a, model.b, model.c
    n = a.shape[0]
    # LQR with the integral of the hub-angle error, z' = theta - theta_d.
    a_i = np.block([[a, np.zeros((n, 1))], [c[:1], np.zeros((1, 1))]])
    b_i = np.vstack([b, np.zeros((1, 1))])
    # Weights: theta - theta_d 1 deg, tip 1 m, their rates 30 deg/s and
    # 3 m/s, the integral 30 deg s; the torque 1 N m. A heavier weight on the
    # tip makes the non-collocated tip feedback destabilise the modes above
    # the model (spillover: checked below on the full model).
    cq = np.block([[c, np.zeros((4, 1))], [np.zeros((1, n)), np.ones((1, 1))]])
    scale = np.array([np.radians(1), 1.0, np.radians(30), 3.0, np.radians(30)])
    q = cq.T @ np.diag(1 / scale**2) @ cq
    q = 0.5 * (q + q.T)  # symmetric to rounding
    k, _, _ = control.lqr(a_i, b_i, q, np.eye(1))
    k_th, k_tip, k_thd, k_tipd = (k[:, :n] @ np.linalg.inv(c))[0]
    k_z = k[0, n]
    # The law on the measured signals y = (theta, theta_d, theta_dot, tip):
    # states z (the integral) and x_f (the tip low-passed at 300 rad/s, whose
    # difference from the tip gives its rate: (tip - x_f) / tau_f).
    tau_f = 1 / 300
    law = (
        [[0.0, 0.0], [0.0, -1 / tau_f]],
        [[1.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1 / tau_f]],
        [[-k_z, k_tipd / tau_f]],
        [[-k_th, k_th, -k_thd, -k_tip - k_tipd / tau_f]],
    )
    inputs = ["theta", "theta_d", "theta_dot", "tip"]
    return fq.LinearController.from_system(law, inputs=inputs), reduced


def spectral_abscissa(plant: fq.LTI, law: fq.LinearController) -> float:
    """Largest real part of the linear closed loop (no quantizer, no dead
    zone) of a plant with outputs (theta, theta_dot, tip) and the law."""
    p = plant.select(inputs=["tau"], outputs=["theta", "theta_dot", "tip"])
    cols = [0, 2, 3]  # the law's inputs but theta_d, a constant
    ac, bc = np.array(law.a), np.array(law.b)[:, cols]
    cc, dc = np.array(law.c)[None, :], np.array(law.d)[None, cols]
    a = np.block([[p.a + p.b @ dc @ p.c, p.b @ cc], [bc @ p.c, ac]])
    return float(np.linalg.eigvals(a).real.max())


def table(rows: dict[str, dict[str, float]]) -> str:
    keys = list(next(iter(rows.values())))
    head = "| metric | " + " | ".join(rows) + " |"
    lines = [head, "|" + "---|" * (len(rows) + 1)]
    for k in keys:
        lines.append(f"| {k} | " + " | ".join(f"{rows[r][k]:.4g}" for r in rows) + " |")
    return "\n".join(lines)


def scatter(df: Any) -> str:
    ok = df[df["status"] == "ok"]
    err = ok["steady_state_error_rad"]
    return (
        f"{len(ok)}/{len(df)} ok; overshoot median {ok['overshoot_pct'].median():.3g} %, "
        f"95th pct {ok['overshoot_pct'].quantile(0.95):.3g} %; settled in "
        f"{ok['settling_time_s'].notna().mean():.0%}, median "
        f"{ok['settling_time_s'].median():.3g} s; |tip steady| 95th pct "
        f"{1e3 * ok['tip_steady_m'].abs().quantile(0.95):.3g} mm; "
        f"|steady error| 95th pct {np.degrees(err.abs().quantile(0.95)):.3g} deg"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="plant-scatter samples per law")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--pid-scatter", action="store_true", help="also sweep PID's scatter")
    args = ap.parse_args()
    t0 = time.perf_counter()

    pid = fq.scenarios.paper("pid")
    law, reduced = design(pid)
    lqr = pid.replace(controller=law, name="lqr")
    print(f"design: gains {law.d}, {len(law.a)} controller states")
    # The linear closed loops: on the reduced model, and on the full export
    # of the same grid (the modes above the model included).
    print(
        f"closed-loop spectral abscissa [1/s]: reduced {spectral_abscissa(reduced, law):.3g}, "
        f"full {spectral_abscissa(fq.lti(pid, outputs=['theta', 'theta_dot', 'tip']), law):.3g}"
    )

    runs = {
        "LQR (reduced model)": lqr,
        "PID": pid,
        "proposed": fq.scenarios.paper("proposed"),
    }
    rows = {name: fq.simulate(sc).metrics() for name, sc in runs.items()}
    print("\nTable I (paper's scenario, quantizer and dead zone, 10 s):\n")
    settings = ("settle_band", "steady_window_s")
    print(table({n: {k: v for k, v in m.items() if k not in settings} for n, m in rows.items()}))

    space = {
        **{f"plant.{p}": ("uniform", 0.8 * v, 1.2 * v) for p, v in
           [("EI", pid.plant.EI), ("rho", pid.plant.rho), ("I", pid.plant.I),
            ("c", pid.plant.c), ("T", pid.plant.T)]},
        "dead_zone.l1": ("uniform", 0.5 * pid.dead_zone.l1, 1.5 * pid.dead_zone.l1),
        "dead_zone.l2": ("uniform", 1.5 * pid.dead_zone.l2, 0.5 * pid.dead_zone.l2),
    }  # fmt: skip
    laws = [("LQR", lqr)] + ([("PID", pid)] if args.pid_scatter else [])
    print(f"\nplant scatter, {args.n} samples:")
    for name, sc in laws:
        t = time.perf_counter()
        df = fq.sweep(sc, space, n=args.n, seed=args.seed, progress=False)
        print(f"  {name}: {scatter(df)} ({time.perf_counter() - t:.1f} s)")

    # Cost per run, side by side: best of 5 alternating runs of each.
    best = {"PID": np.inf, "LQR": np.inf}
    for _ in range(5):
        for name, sc in (("PID", pid), ("LQR", lqr)):
            t = time.perf_counter()
            fq.simulate(sc)
            best[name] = min(best[name], time.perf_counter() - t)
    print(
        f"\ncost of a 10 s run: PID {1e3 * best['PID']:.2f} ms, LQR {1e3 * best['LQR']:.2f} ms "
        f"(ratio {best['LQR'] / best['PID']:.2f})"
    )
    print(f"total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
