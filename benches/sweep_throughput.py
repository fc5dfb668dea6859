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

Run:  python benches/sweep_throughput.py [--n 2000] [--dt 1e-4] [--t-end 10] [--preset rig]
"""

from __future__ import annotations

import argparse
import time

import flexquant as fq
from flexquant import _core


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="samples per thread setting")
    ap.add_argument("--dt", type=float, default=None, help="plant step (default: the preset's)")
    ap.add_argument("--t-end", type=float, default=10.0, help="horizon [s] (default 10)")
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", choices=("paper", "rig"), default="paper")
    args = ap.parse_args()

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


if __name__ == "__main__":
    main()
