"""The default scheme's cost and accuracy, side by side in one process.

For each law of the paper on its chain (hysteresis quantizer and dead
zone), run at the defaults' grid and step (16 Hermite elements,
dt = 1e-4 s, 10 s): the exponential scheme (the default) and the
trapezoidal rule (the default before it), best of 7 alternating runs each,
and each one's RMS tip error relative to max |tip| against 64 elements
stepped exactly at the same dt. A last row does the same for the undamped
free response, whose error against the continuum's exact modal series is
held by `crates/fm_core/tests/physics_free_response.rs`.

Run:  python benches/defaults.py
"""

from __future__ import annotations

import time

import flexquant as fq
import numpy as np

SCHEMES = ("exponential", "implicit")
REPEATS = 7


def rel_rms(tip: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((tip - ref) ** 2)) / np.max(np.abs(ref)))


def cases() -> dict[str, fq.Scenario]:
    defaults = fq.Scenario()
    grid = dict(n_nodes=defaults.n_nodes, dt=defaults.dt, stride=defaults.stride)
    out = {
        m: fq.scenarios.paper(m).replace(store_profile=False, **grid)
        for m in ("none", "pid", "adaptive", "proposed")
    }
    out["free, undamped"] = defaults.replace(
        plant=fq.PlantParams(c=0.0), disturbance=fq.NoDisturbance(), store_profile=False
    )
    return out


def main() -> None:
    head = [
        "run",
        "exponential",
        "trapezoidal",
        "ratio",
        "exponential vs 64 el.",
        "trap. vs 64 el.",
    ]
    print("| " + " | ".join(head) + " |")
    print("|---|---|---|---|---|---|")
    for name, sc in cases().items():
        ref = fq.simulate(sc, n_nodes=64, scheme="exponential").tip
        best = {s: np.inf for s in SCHEMES}
        err = {}
        for _ in range(REPEATS):
            for s in SCHEMES:
                t0 = time.perf_counter()
                tip = fq.simulate(sc, scheme=s).tip
                best[s] = min(best[s], time.perf_counter() - t0)
                err[s] = rel_rms(tip, ref)
        e, i = best["exponential"], best["implicit"]
        print(
            f"| {name} | {1e3 * e:.1f} ms | {1e3 * i:.1f} ms | {e / i:.2f} "
            f"| {100 * err['exponential']:.2f}% | {100 * err['implicit']:.2f}% |"
        )


if __name__ == "__main__":
    main()
