"""Reproducing the paper's simulation study
========================================

Reproduce the paper's simulation study from Python (what ``flexquant reproduce``
does): its tables and figures go to OUT_DIR; the script prints Table I beside
the paper's, and draws the three laws' hub angle and tip deflection in one
figure, ``OUT_DIR/compared.png``.

Run: ``python examples/paper_reproduction.py [OUT_DIR]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import flexquant as fq
import matplotlib.pyplot as plt
from flexquant.reproduce import PAPER_TABLE1, reproduce


def main(out: str = "out") -> None:
    res = reproduce(out, progress=lambda stage: print(f"running {stage} ..."))
    for method in ("proposed", "pid", "adaptive"):
        m = res["results"][method].metrics()
        print(f"\n{method}:")
        for key, paper in PAPER_TABLE1[method].items():
            p = "N/A" if paper is None else f"{paper:.4g}"
            print(f"  {key:<24} ours {m[key]:<10.4g} paper {p}")
    # Any scenario field can be changed; here the ideal actuator chain:
    ideal = fq.simulate(fq.scenarios.paper("pid").replace(quantizer=None, dead_zone=None))
    print("\nPID on the ideal chain:", {k: round(v, 4) for k, v in ideal.metrics().items()})

    fig, (angle, tip) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for method in ("proposed", "pid", "adaptive"):
        r = res["results"][method]
        angle.plot(r.t, r.theta, label=method)
        tip.plot(r.t, r.tip, lw=0.8, label=method)
    angle.axhline(r.scenario.theta_d, color="k", ls="--", lw=0.8, label="theta_d")
    angle.set_ylabel("hub angle [rad]")
    tip.set_ylabel("tip deflection [m]")
    tip.set_xlabel("t [s]")
    angle.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(Path(out) / "compared.png", dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:])
