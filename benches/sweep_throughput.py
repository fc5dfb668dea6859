"""Throughput of flexquant.sweep on the paper's proposed-controller scenario.

N samples (``--n``, default 2000) of ``scenarios.paper("proposed")`` (10 s
simulated, the preset's exponential scheme at dt = 2 ms unless ``--dt``) with the gains k and
k_theta drawn uniformly within +-20% of the paper's (10, 90). The same
samples run with threads=1 and threads=2 in one process; prints runs/s,
the parallel efficiency (speed-up / 2) and the time 10,000 runs would take.

At the preset's dt a run costs about 10 ms on one core, so the default N
takes well under a minute per thread setting.

``--preset rig`` runs ``scenarios.rig("proposed")`` instead (the rig model:
1 kHz control through the sensors, 0.1 ms plant steps with the motor's
back-EMF), with the same +-20% spread of k and k_theta.

With ``--laws`` it compares instead, side by side in one process, the
costs of one law written three ways: built in (``PIDController``), as
expressions (``ExpressionController``) and in Python (``PythonController``,
serial and in 2 worker processes): single runs of the paper's PID preset
(fastest of 9, the cases taking turns) and a sweep of N samples (default
200) over the dead zone's l1 and the quantizer's u_min; and single runs of
the proposed law built in and as expressions.

Run:  python benches/sweep_throughput.py [--n 2000] [--dt 1e-4] [--t-end 10] [--preset rig]
      python benches/sweep_throughput.py --laws [--n 200]
"""

from __future__ import annotations

import argparse
import math
import time

import flexquant as fq
import numpy as np
from flexquant import _core


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="samples per thread setting")
    ap.add_argument("--dt", type=float, default=None, help="plant step (default: the preset's)")
    ap.add_argument("--t-end", type=float, default=10.0, help="horizon [s] (default 10)")
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", choices=("paper", "rig"), default="paper")
    ap.add_argument("--laws", action="store_true", help="built-in vs expression vs Python")
    args = ap.parse_args()
    if args.laws:
        compare_laws(200 if args.n == 2000 else args.n, args.t_end, args.seed)
        return

    sc = fq.scenarios.preset(args.preset, "proposed").replace(t_end=args.t_end)
    if args.dt is not None:
        sc = sc.replace(dt=args.dt)
    k, kt = sc.controller.k, sc.controller.k_theta
    space = {
        "controller.k": ("uniform", 0.8 * k, 1.2 * k),
        "controller.k_theta": ("uniform", 0.8 * kt, 1.2 * kt),
    }
    backend = "_core.simulate_batch" if hasattr(_core, "simulate_batch") else "Python fallback"
    print(
        f"{sc.name}: t_end = {sc.t_end:g} s, dt = {sc.dt:g} s "
        f"({round(sc.t_end / sc.dt)} steps/run), N = {args.n}, backend {backend}"
    )
    rate = {}
    frames = {}
    for threads in (1, 2):
        t0 = time.perf_counter()
        df = fq.sweep(
            sc, space, n=args.n, seed=args.seed, threads=threads, chunk_size=args.chunk_size,
            progress=False,
        )  # fmt: skip
        elapsed = time.perf_counter() - t0
        rate[threads] = args.n / elapsed
        frames[threads] = df
        counts = ", ".join(f"{s} {c}" for s, c in df["status"].value_counts().items())
        print(
            f"threads={threads}: {elapsed:8.2f} s  {rate[threads]:8.3f} runs/s  "
            f"({1e3 / rate[threads]:.1f} ms/run; {counts})"
        )
    same = frames[1].drop(columns=[]).equals(frames[2])
    eff = rate[2] / rate[1] / 2.0
    print(f"parallel efficiency (2 threads): {100 * eff:.0f}%  (speed-up {rate[2] / rate[1]:.2f}x)")
    print(f"threads=1 and threads=2 frames identical: {same}")
    best = max(rate.values())
    print(f"estimate for 10,000 runs at {best:.3f} runs/s: {1e4 / best:.0f} s")


def _interleaved(cases: dict[str, fq.Scenario], rounds: int = 9) -> dict[str, float]:
    """The fastest of ``rounds`` single runs of each case, the cases taking
    turns (a shared machine's load then falls on all of them alike)."""
    for sc in cases.values():
        fq.simulate(sc)  # the step's set-up is cached after the first run
    best = dict.fromkeys(cases, math.inf)
    for _ in range(rounds):
        for name, sc in cases.items():
            t0 = time.perf_counter()
            fq.simulate(sc)
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def _laws(method: str) -> dict[str, fq.Scenario]:
    """The paper preset's law built in, as expressions and (PID) in Python."""
    sc = fq.scenarios.paper(method)
    p = sc.controller
    theta_n = {"theta_n": "theta - theta_d"}
    out = {"built-in": sc}
    if method == "pid":
        out["expression"] = sc.replace(
            controller=fq.ExpressionController(
                command="-kp*theta_n - kd*theta_dot - ki*integral",
                params={"kp": p.kp, "ki": p.ki, "kd": p.kd},
                defs=theta_n,
                states={"integral": ("theta_n", 0.0)},
            )
        )
        kp, ki, kd = p.kp, p.ki, p.kd

        def law(m: fq.Measurement, x: tuple[float]) -> float:
            return -kp * (m.theta - m.theta_d) - kd * m.theta_dot - ki * x[0]

        out["python"] = sc.replace(
            controller=fq.PythonController(
                law, rates=lambda m, x: (m.theta - m.theta_d,), states={"integral": 0.0}
            )
        )
    else:
        mu = {f"mu{i + 1}": v for i, v in enumerate(p.mu)}
        gains = {n: getattr(p, n) for n in ("k", "k_theta", "beta", "k1", "o2", "w")}
        out["expression"] = sc.replace(
            controller=fq.ExpressionController(
                command="-e1_hat^2 * n^2 * u_a / (abs(e1_hat*n*u_a) + w)",
                params={**gains, **mu},
                defs={
                    **theta_n,
                    "u_a": "theta_dot + beta*theta_n",
                    "n": "k*u_a + I_hat*beta*theta_dot + (T_hat + k1)*tip + k_theta*theta_n"
                    " + tanh(u_a/o2)*r_hat",
                },
                states={
                    "e1_hat": ("mu1*u_a*n - mu1*mu2*e1_hat", p.e1_hat0),
                    "I_hat": ("mu3*u_a*beta*theta_dot - mu3*mu4*I_hat", p.i_hat0),
                    "r_hat": ("mu5*u_a*tanh(u_a/o2) - mu5*mu6*r_hat", p.r_hat0),
                    "T_hat": ("mu7*u_a*tip - mu7*mu8*T_hat", p.t_hat0),
                },
            )
        )
    return out


def compare_laws(n: int, t_end: float, seed: int) -> None:
    print("single runs of the paper presets (10 s, 5000 steps), fastest of 9, interleaved:")
    for method in ("pid", "proposed"):
        runs = _interleaved({k: v.replace(t_end=t_end) for k, v in _laws(method).items()})
        base = runs["built-in"]
        text = ", ".join(f"{k} {1e3 * v:.2f} ms ({v / base:.2f}x)" for k, v in runs.items())
        print(f"  {method}: {text}")
    # The plant stays the preset's: its step set-up is then cached for every case alike.
    space = {"dead_zone.l1": ("uniform", 0.1, 0.3), "quantizer.u_min": ("uniform", 0.01, 0.03)}
    print(f"sweep of the PID preset, N = {n} samples:")
    rates = {}
    frames = {}
    cases = [(k, v, {"threads": 1}) for k, v in _laws("pid").items()]
    cases.append(("python, 2 processes", _laws("pid")["python"], {"processes": 2}))
    for name, sc, kw in cases:
        t0 = time.perf_counter()
        df = fq.sweep(sc.replace(t_end=t_end), space, n=n, seed=seed, progress=False, **kw)
        elapsed = time.perf_counter() - t0
        rates[name] = n / elapsed
        frames[name] = df
        base = rates["built-in"]
        print(
            f"  {name:>20}: {1e3 * elapsed / n:7.2f} ms/sample, {rates[name]:7.1f} samples/s "
            f"({base / rates[name]:.2f}x the built-in's time)"
        )
    ref = frames["built-in"]["settling_time_s"].to_numpy()
    for name, df in frames.items():
        got = df["settling_time_s"].to_numpy()
        same = int(np.sum((np.abs(got - ref) <= 1e-9) | (np.isnan(got) & np.isnan(ref))))
        ok = int((df["status"] == "ok").sum())
        print(f"  {name:>20}: {ok} ok, settling time equal to the built-in's in {same} of {n}")


if __name__ == "__main__":
    main()
