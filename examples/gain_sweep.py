"""Robustness map of the PID baseline
==================================

(kp, kd) robustness map of the paper's PID baseline with a random dead-zone width.

A 6 x 5 grid of (kp, kd) around the paper's (20, 5); at each grid point
``--n`` draws of the dead-zone widths l1 ~ U(0.05, 0.4), l2 ~ U(-0.4, -0.05).
The map shows the median settling time over the draws (grey: not settled
within the horizon); cells where some draws diverged or were invalid are
marked with a red cross. ``--dask`` runs the same sweep on a local dask
cluster (2 worker processes) and checks it equals the in-process run.

Run: ``python examples/gain_sweep.py [--n 8] [--t-end 5] [--dask] [--out gain_sweep.png]``
"""

from __future__ import annotations

import argparse
import time

import flexquant as fq
import matplotlib
import numpy as np
from flexquant import sweeps as sw
from flexquant.plotting import plot_robustness_map

matplotlib.use("Agg")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--n", type=int, default=8, help="dead-zone draws per grid point")
    ap.add_argument("--t-end", type=float, default=5.0, help="horizon [s]")
    ap.add_argument("--dt", type=float, default=1e-4, help="plant step [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dask", action="store_true", help="also run on a dask LocalCluster")
    ap.add_argument("--out", default="gain_sweep.png", help="PNG of the map")
    args = ap.parse_args()

    sc = fq.scenarios.paper("pid").replace(t_end=args.t_end, dt=args.dt, stride=100)
    space = {
        "controller.kp": [5.0, 10.0, 20.0, 40.0, 80.0, 160.0],
        "controller.kd": [1.0, 2.5, 5.0, 10.0, 20.0],
        "dead_zone.l1": ("uniform", 0.05, 0.4),
        "dead_zone.l2": ("uniform", -0.4, -0.05),
    }
    t0 = time.perf_counter()
    df = fq.sweep(sc, space, n=args.n, seed=args.seed)
    print(f"local: {len(df)} runs in {time.perf_counter() - t0:.1f} s")
    print(df["status"].value_counts().to_string())

    if args.dask:
        from dask.distributed import Client, LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
            with Client(cluster) as client:
                t0 = time.perf_counter()
                ddf = fq.sweep(sc, space, n=args.n, seed=args.seed, client=client, chunk_size=16)
                print(f"dask:  {len(ddf)} runs in {time.perf_counter() - t0:.1f} s")
        same = all(
            np.array_equal(df[c].to_numpy(), ddf[c].to_numpy(), equal_nan=True) for c in sw.METRICS
        )
        print(f"dask result equals the local one bit for bit: {same}")

    fig, ax = plot_robustness_map(df, "controller.kp", "controller.kd", "settling_time_s")
    ax.set_title(f"PID median settling time [s], n = {args.n} (grey: not settled)", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
