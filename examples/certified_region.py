"""Certified gains against stable gains
====================================

Where Theorem 1 certifies the proposed controller's gains, against where the
simulated loop is stable: a (k, beta) grid around the paper's (10, 0.18).

Each cell is one 10 s run of the paper's proposed-controller scenario (the
paper preset: exponential scheme, dt = 2 ms, the loop closed implicitly) with
k and beta changed; `certify=True` adds the
closed-form certificate of each cell. "Stable" here means the run went to the
end without the divergence stop and its final hub error is below the initial
one (``|theta_n|`` over the last second < 15 deg). The map shades that share, and
hatches the cells the certificate does not cover.

Run: ``python examples/certified_region.py [--t-end 10] [--out certified_region.png]``
"""

from __future__ import annotations

import argparse
import math
import time

import flexquant as fq
import matplotlib
import numpy as np
from flexquant.plotting import plot_certified_map

matplotlib.use("Agg")

K = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 200.0]
BETA = [0.02, 0.05, 0.1, 0.15, 0.18, 0.19, 0.3, 1.0, 3.0, 10.0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--t-end", type=float, default=10.0, help="horizon [s]")
    ap.add_argument("--dt", type=float, default=None, help="plant step [s] (default: the preset's)")
    ap.add_argument("--out", default="certified_region.png", help="PNG of the map")
    args = ap.parse_args()

    sc = fq.scenarios.paper("proposed").replace(t_end=args.t_end, stride=50)
    if args.dt is not None:
        sc = sc.replace(dt=args.dt, stride=max(1, round(0.1 / args.dt)))
    start = time.perf_counter()
    df = fq.sweep(sc, {"controller.k": K, "controller.beta": BETA}, certify=True)
    wall = time.perf_counter() - start
    # Stable: ran to the end, and the steady hub error is below the initial 15 deg.
    df["status_raw"] = df["status"]
    stable = (df["status"] == "ok") & (df["steady_state_error_rad"] < math.radians(15.0))
    df["status"] = np.where(stable, "ok", "unstable")
    fig, ax = plot_certified_map(df, "controller.k", "controller.beta")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)

    n = len(df)
    cert = df["certified"].to_numpy()
    stab = stable.to_numpy()
    print(f"{n} runs in {wall:.0f} s; wrote {args.out}")
    print(
        f"certified: {cert.sum()}, stable: {stab.sum()}, certified and stable: "
        f"{(cert & stab).sum()}, certified but unstable: {(cert & ~stab).sum()}, "
        f"stable but not certified: {(~cert & stab).sum()}"
    )
    print("\nper cell: k, beta, certified (limiting condition), run status, steady error [rad]")
    for _, r in df.iterrows():
        print(
            f"  k={r['controller.k']:<5g} beta={r['controller.beta']:<5g} "
            f"{'cert' if r['certified'] else '    '} ({r['certify_limit']:<7}) "
            f"{r['status_raw']:<9} {r['steady_state_error_rad']:.3g}"
        )


if __name__ == "__main__":
    main()
