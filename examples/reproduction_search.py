"""Searching the parameters the paper leaves unstated
==================================================

Search the parameters the paper leaves unstated for the closest match to
its Table I, and measure how sensitive each cell is to them.

Unstated: the adaptation rates mu1..mu8 (a1..a4 for the baseline), the initial
estimates, the quantizer's u_min and eps, and the step / control period. The
search is a seeded random search (log-uniform where a scale is unknown); the
match loss of a sample is the mean ``|log(ours / paper)|`` over the method's
Table I cells that are numbers in the paper (tip max is excluded: it is the
initial condition). Sensitivity is the Spearman rank correlation between each
parameter and each cell over all samples.

Run: ``python examples/reproduction_search.py [--samples 200] [--seed 1]``
Prints markdown tables (REPRODUCTION.md quotes them).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp

import flexquant as fq
import numpy as np
from flexquant.reproduce import PAPER_TABLE1
from scipy.stats import spearmanr

CELLS = ("overshoot_pct", "settling_time_s", "steady_state_error_rad",
         "tip_peak_to_peak_m", "tip_steady_m")  # fmt: skip
TS_CHOICES = (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3)


def sample(method: str, rng: np.random.Generator) -> dict[str, float]:
    def logu(lo: float, hi: float) -> float:
        return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))

    p = {
        "u_min": logu(1e-3, 0.2),
        "eps": float(rng.uniform(0.2, 0.95)),
        "ts": float(rng.choice(TS_CHOICES)),
    }
    if method == "proposed":
        for i in range(1, 9):
            p[f"mu{i}"] = logu(1e-3, 10.0)
        p["e1_hat0"] = logu(0.2, 5.0)
    elif method == "adaptive":
        for i in range(1, 5):
            p[f"a{i}"] = logu(1e-3, 10.0)
    return p


def scenario(method: str, p: dict[str, float]) -> fq.Scenario:
    sc = fq.scenarios.paper(method)
    ts = p["ts"]
    dt = min(ts, 1e-4)
    ctl = sc.controller
    if method == "proposed":
        ctl = fq.ProposedController(mu=tuple(p[f"mu{i}"] for i in range(1, 9)),
                                    e1_hat0=p["e1_hat0"])  # fmt: skip
    elif method == "adaptive":
        ctl = fq.AdaptiveController(a1=p["a1"], a2=p["a2"], a3=p["a3"], a4=p["a4"])
    return sc.replace(
        controller=ctl,
        quantizer=fq.HysteresisQuantizer(u_min=p["u_min"], eps=p["eps"]),
        dt=dt,
        ts=ts,
        stride=max(1, round(1e-3 / dt)),
        store_profile=False,
    )


def loss(method: str, m: dict[str, float]) -> float:
    terms = []
    for key in CELLS:
        ref = PAPER_TABLE1[method][key]
        ours = m[key]
        if key == "overshoot_pct":
            # The paper's "N/A" means no overshoot; compare on a 0.1% floor.
            ref, ours = (0.0 if ref is None else ref) + 0.1, ours + 0.1
        if ref is None:
            continue
        if not math.isfinite(ours):
            ours = 10.0 * ref  # not settled: counted as 10x off
        terms.append(abs(math.log(max(ours, 1e-12) / ref)))
    return float(np.mean(terms))


def evaluate(args: tuple[str, dict[str, float]]) -> dict[str, float]:
    method, p = args
    try:
        m = fq.simulate(scenario(method, p)).metrics()
    except fq.errors.DivergedError:
        return {**p, "status": "diverged"}
    return {**p, **{k: m[k] for k in CELLS}, "loss": loss(method, m), "status": "ok"}


def search(method: str, n: int, seed: int) -> list[dict[str, float]]:
    rng = np.random.default_rng([seed, fq.scenarios.METHODS.index(method)])
    jobs = [(method, sample(method, rng)) for _ in range(n)]
    with mp.get_context("spawn").Pool(2) as pool:
        return pool.map(evaluate, jobs, chunksize=4)


def report(method: str, rows: list[dict[str, float]]) -> None:
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"\n### {method}: {len(ok)} of {len(rows)} samples ran to the end "
          f"({len(rows) - len(ok)} diverged)\n")  # fmt: skip
    if not ok:
        return
    ok.sort(key=lambda r: r["loss"])
    params = [k for k in rows[0] if k not in CELLS and k not in ("loss", "status")]
    print("| | " + " | ".join(CELLS) + " | loss |")
    print("|---|" + "---|" * (len(CELLS) + 1))
    paper = PAPER_TABLE1[method]
    print("| paper | " + " | ".join("N/A" if paper[k] is None else f"{paper[k]:.4g}"
                                    for k in CELLS) + " | |")  # fmt: skip
    for r in ok[:3]:
        print("| best | " + " | ".join(f"{r[k]:.4g}" for k in CELLS) + f" | {r['loss']:.3f} |")
    print("\nBest sample's parameters: " + ", ".join(f"{k} = {ok[0][k]:.3g}" for k in params))
    print("\nRange over all finished samples (min / median / max):\n")
    for k in CELLS:
        v = np.array([r[k] for r in ok], dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            print(f"- {k}: {v.min():.4g} / {np.median(v):.4g} / {v.max():.4g}"
                  f" ({np.isfinite([r[k] for r in ok]).sum()} finite)")  # fmt: skip
    print("\nSpearman rank correlation of each cell with each parameter "
          "(|rho| > 0.3 marked):\n")  # fmt: skip
    print("| parameter | " + " | ".join(CELLS) + " |")
    print("|---|" + "---|" * len(CELLS))
    for p in params:
        cells = []
        for k in CELLS:
            x = np.array([r[p] for r in ok], dtype=float)
            y = np.array([r[k] for r in ok], dtype=float)
            y = np.where(np.isfinite(y), y, 1e3)  # unsettled ranks last
            rho = spearmanr(x, y).statistic if np.ptp(x) > 0 and np.ptp(y) > 0 else 0.0
            cells.append(f"**{rho:+.2f}**" if abs(rho) > 0.3 else f"{rho:+.2f}")
        print(f"| {p} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n")[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--methods", nargs="+", default=["proposed", "pid", "adaptive"])
    args = ap.parse_args()
    for method in args.methods:
        report(method, search(method, args.samples, args.seed))


if __name__ == "__main__":
    main()
