"""Reproducing the paper's simulation study
========================================

Reproduce the paper's simulation study from Python (what `flexquant reproduce` does).

Run: ``python examples/paper_reproduction.py [OUT_DIR]``
"""

from __future__ import annotations

import sys

import flexquant as fq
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


if __name__ == "__main__":
    main(*sys.argv[1:])
