"""Throughput of flexquant's sweep engines on the paper's proposed-controller scenario.

N samples (``--n``, default 1000) of ``scenarios.paper("proposed")`` (10 s
simulated, the preset's exponential scheme at dt = 2 ms, the loop closed
implicitly) with the gains k and k_theta drawn uniformly within +-20% of
the paper's (10, 90), run in one process, side by side:

- the single-run loop: ``flexquant.simulate`` on each sample's scenario
  (a tenth of the samples);
- ``flexquant.sweep(engine="dense")`` (the present engine: each sample as
  ``simulate`` runs it) on 1 and 2 threads;
- ``flexquant.sweep(engine="modal")`` (the modal engine) on 1 and 2 threads;
- a plant-scatter sweep (EI and rho within +-10% besides the gains, every
  sample its own plant; ``--scatter-n``) on both engines, 2 threads.

Each timed setting runs ``--rounds`` times, alternating, and its best round
counts (the machine is shared). Prints runs/s, the ratios, the parallel
efficiency (speed-up / 2), the time 1e6 samples would take, whether the
modal frames are identical across thread counts and chunk sizes, the
largest difference of the modal metrics from the dense ones, and the
process's peak memory.

``--preset FAMILY`` runs ``scenarios.preset(FAMILY, "proposed")`` instead.
``quanser``: the paper's plant with 1 kHz control, a sampled loop, which
the modal engine runs. ``rig`` and ``rig_volts``: the rig model (1 kHz
control through the sensors, 0.1 ms plant steps with the motor's back-EMF).

With ``--rig`` it measures instead, side by side in one process on 2
threads, the rig's Monte Carlo against the paper preset's: ``rig("pid")``
over kp, kd (+-20%) and the strain gauge's noise (0 to 20 mV), and
``rig("proposed")`` over k, k_theta (+-20%) and the same noise, each on
both engines, beside ``paper("proposed")`` over k, k_theta on the modal
engine (N samples each, default 200); then whether the modal rig frames
are identical across thread counts and chunk sizes, and how far their
metrics are from the dense ones.

With ``--laws`` it compares instead, side by side in one process, the
costs of one law written three ways: built in (``PIDController``), as
expressions (``ExpressionController``) and in Python (``PythonController``,
serial and in 2 worker processes): single runs of the paper's PID preset
(fastest of 9, the cases taking turns) and a sweep of N samples (default
200) over the dead zone's l1 and the quantizer's u_min; and single runs of
the proposed law built in and as expressions.

With ``--two-link`` it measures, side by side in one process, a sweep of
the two-link arm (``scenarios.two_link("pid")``, 10 s, both joints' kp
and the elbow's mass within +-20%) on 1 and 2 threads beside the rig's
PID sweep over kp and kd (+-20%) on the dense engine, N samples each
(default 40), the arm's sweep with each link on 2 modes (``modes=2``), and
whether the arm's frames are identical across thread counts.

Run:  python benches/sweep_throughput.py [--n 1000] [--scatter-n 200] [--rounds 2] [--preset FAMILY]
      python benches/sweep_throughput.py --two-link [--n 40] [--rounds 2]
      python benches/sweep_throughput.py --laws [--n 200]
      python benches/sweep_throughput.py --rig [--n 200] [--rounds 2]
"""

from __future__ import annotations

import argparse
import math
import resource
import time
from typing import Any

import flexquant as fq
import numpy as np
import pandas as pd
from flexquant import sweeps

METRICS = list(sweeps.METRICS)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="samples per engine and thread setting")
    ap.add_argument("--scatter-n", type=int, default=200, help="samples of the plant-scatter sweep")
    ap.add_argument("--rounds", type=int, default=2, help="timed rounds per setting (best counts)")
    ap.add_argument("--dt", type=float, default=None, help="plant step (default: the preset's)")
    ap.add_argument("--t-end", type=float, default=10.0, help="horizon [s] (default 10)")
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", choices=fq.scenarios.FAMILIES, default="paper")
    ap.add_argument("--laws", action="store_true", help="built-in vs expression vs Python")
    ap.add_argument("--rig", action="store_true", help="the rig's sweeps beside the paper's")
    ap.add_argument("--two-link", action="store_true", help="the arm's sweep beside the rig's")
    args = ap.parse_args()
    if args.two_link:
        compare_two_link(40 if args.n == 1000 else args.n, args.rounds, args.t_end, args.seed)
        return
    if args.laws:
        compare_laws(200 if args.n == 1000 else args.n, args.t_end, args.seed)
        return
    if args.rig:
        compare_rig(200 if args.n == 1000 else args.n, args.rounds, args.t_end, args.seed)
        return

    sc = fq.scenarios.preset(args.preset, "proposed").replace(t_end=args.t_end)
    if args.dt is not None:
        sc = sc.replace(dt=args.dt)
    k, kt = sc.controller.k, sc.controller.k_theta
    space: dict[str, Any] = {
        "controller.k": ("uniform", 0.8 * k, 1.2 * k),
        "controller.k_theta": ("uniform", 0.8 * kt, 1.2 * kt),
    }
    ei, rho = sc.plant.EI, sc.plant.rho
    scatter = dict(space)
    scatter["plant.EI"] = ("uniform", 0.9 * ei, 1.1 * ei)
    scatter["plant.rho"] = ("uniform", 0.9 * rho, 1.1 * rho)
    print(
        f"{sc.name}: t_end = {sc.t_end:g} s, dt = {sc.dt:g} s "
        f"({round(sc.t_end / sc.dt)} steps/run), N = {args.n}, rounds = {args.rounds}"
    )

    def run(engine: str, threads: int, n: int, sp: dict[str, Any], chunk: int) -> pd.DataFrame:
        return fq.sweep(
            sc, sp, n=n, seed=args.seed, threads=threads, chunk_size=chunk,
            progress=False, engine=engine,
        )  # fmt: skip

    settings = [("dense", 1), ("dense", 2), ("modal", 1), ("modal", 2)]
    best: dict[Any, float] = {}
    frames: dict[Any, pd.DataFrame] = {}
    n_single = max(args.n // 10, 1)
    singles = [
        sc.set("controller.k", float(r["controller.k"])).set(
            "controller.k_theta", float(r["controller.k_theta"])
        )
        for _, r in run("dense", 1, n_single, space, args.chunk_size).iterrows()
    ]
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        for s in singles:
            fq.simulate(s)
        best["simulate"] = max(best.get("simulate", 0.0), n_single / (time.perf_counter() - t0))
        for key in settings:
            t0 = time.perf_counter()
            frames[key] = run(*key, args.n, space, args.chunk_size)
            rate = args.n / (time.perf_counter() - t0)
            best[key] = max(best.get(key, 0.0), rate)
        for engine in ("dense", "modal"):
            key = ("scatter", engine)
            t0 = time.perf_counter()
            frames[key] = run(engine, 2, args.scatter_n, scatter, args.chunk_size)
            best[key] = max(best.get(key, 0.0), args.scatter_n / (time.perf_counter() - t0))

    def line(name: str, rate: float, df: pd.DataFrame | None = None) -> None:
        counts = (
            ""
            if df is None
            else "; " + ", ".join(f"{s} {c}" for s, c in df["status"].value_counts().items())
        )
        print(f"{name:28s} {rate:8.1f} runs/s  ({1e3 / rate:6.2f} ms/run{counts})")

    line("simulate loop, 1 thread", best["simulate"])
    for key in settings:
        line(f"sweep {key[0]}, {key[1]} thread(s)", best[key], frames[key])
    for engine in ("dense", "modal"):
        key = ("scatter", engine)
        line(f"plant scatter {engine}, 2 threads", best[key], frames[key])

    d1, d2, m1, m2 = (best[k] for k in settings)
    print(f"modal / dense: {m1 / d1:.2f}x on 1 thread, {m2 / d2:.2f}x on 2 threads")
    print(f"modal / simulate loop: {m1 / best['simulate']:.2f}x on 1 thread")
    print(
        f"parallel efficiency (2 threads): dense {100 * d2 / d1 / 2:.0f}%, "
        f"modal {100 * m2 / m1 / 2:.0f}%"
    )
    sd, sm = best[("scatter", "dense")], best[("scatter", "modal")]
    print(f"plant scatter modal / dense: {sm / sd:.2f}x")
    print(
        f"1e6 samples at {m2:.0f} runs/s (modal, 2 threads): {1e6 / m2 / 60:.1f} min "
        f"(goal 10 min = 1667 runs/s); dense: {1e6 / d2 / 60:.1f} min"
    )

    same_threads = frames[("modal", 1)].equals(frames[("modal", 2)])
    other_chunks = run("modal", 2, args.n, space, max(args.chunk_size // 3, 1))
    same_chunks = other_chunks.equals(frames[("modal", 2)])
    print(
        f"modal frames identical, 1 vs 2 threads: {same_threads}; other chunk size: {same_chunks}"
    )
    print(
        "dense frames identical, 1 vs 2 threads:",
        frames[("dense", 1)].equals(frames[("dense", 2)]),
    )
    for name, dense, modal in (
        ("gains", frames[("dense", 2)], frames[("modal", 2)]),
        ("plant scatter", frames[("scatter", "dense")], frames[("scatter", "modal")]),
    ):
        same_status = (dense["status"] == modal["status"]).all()
        diffs = [f"{m} {_spread(modal, dense, m):.1e}" for m in METRICS]
        print(f"{name}: statuses equal {same_status}; max |modal - dense| / max |dense|: ")
        print("    " + ", ".join(diffs))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {peak:.0f} MB")


def compare_two_link(n: int, rounds: int, t_end: float, seed: int) -> None:
    """The two-link arm's sweep (1 and 2 threads) beside the rig's PID sweep
    (dense, 2 threads), N samples each, best of ``rounds``."""
    arm = fq.scenarios.two_link("pid").replace(t_end=t_end)
    space_arm: dict[str, Any] = {
        f"joints.{j}.controller.kp": ("uniform", 0.8 * kp, 1.2 * kp)
        for j, kp in ((1, arm.joints[0].controller.kp), (2, arm.joints[1].controller.kp))
    }
    space_arm["elbow_mass"] = ("uniform", 0.8 * arm.elbow_mass, 1.2 * arm.elbow_mass)
    rig = fq.scenarios.rig("pid").replace(t_end=t_end)
    space_rig = _gains(rig, ("kp", "kd"))
    cases = {
        "two-link, 1 thread": lambda: fq.sweep(arm, space_arm, n=n, seed=seed, threads=1,
                                               progress=False),
        "two-link, 2 threads": lambda: fq.sweep(arm, space_arm, n=n, seed=seed, threads=2,
                                                progress=False),
        "two-link 2 modes, 2 th.": lambda: fq.sweep(arm.replace(modes=2), space_arm, n=n,
                                                    seed=seed, threads=2, progress=False),
        "rig PID, 2 threads": lambda: fq.sweep(rig, space_rig, n=n, seed=seed, threads=2,
                                               progress=False),
    }  # fmt: skip
    best: dict[str, float] = {}
    frames: dict[str, pd.DataFrame] = {}
    for _ in range(rounds):
        for name, case in cases.items():
            t0 = time.perf_counter()
            frames[name] = case()
            best[name] = max(best.get(name, 0.0), n / (time.perf_counter() - t0))
    print(f"two-link arm vs rig, t_end = {t_end:g} s, N = {n}, best of {rounds}")
    for name, rate in best.items():
        print(f"  {name:<22} {rate:8.2f} runs/s")
    ratio = best["rig PID, 2 threads"] / best["two-link, 2 threads"]
    print(f"  rig / two-link (2 threads): {ratio:.1f}")
    reduced = best["two-link 2 modes, 2 th."] / best["two-link, 2 threads"]
    print(f"  two-link on 2 modes per link / on the full grid (2 threads): {reduced:.1f}")
    one, two = frames["two-link, 1 thread"], frames["two-link, 2 threads"]
    cols = [c for c in one.columns if one[c].dtype.kind == "f"]
    same = all(np.array_equal(one[c], two[c], equal_nan=True) for c in cols)
    print(f"  two-link frames identical on 1 and 2 threads: {same}")


def _gains(sc: fq.Scenario, names: tuple[str, ...]) -> dict[str, Any]:
    """Each of the controller's gains ``names`` uniform within +-20%."""
    out: dict[str, Any] = {}
    for name in names:
        g = getattr(sc.controller, name)
        out[f"controller.{name}"] = ("uniform", 0.8 * g, 1.2 * g)
    return out


def compare_rig(n: int, rounds: int, t_end: float, seed: int) -> None:
    noise = {"sensors.gauge_noise": ("uniform", 0.0, 0.02)}
    paper = fq.scenarios.paper("proposed").replace(t_end=t_end)
    cases: dict[str, tuple[fq.Scenario, dict[str, Any], tuple[str, ...]]] = {
        "paper proposed": (paper, _gains(paper, ("k", "k_theta")), ("modal",)),
    }
    for method, gains in (("pid", ("kp", "kd")), ("proposed", ("k", "k_theta"))):
        sc = fq.scenarios.rig(method).replace(t_end=t_end)
        cases[f"rig {method}"] = (sc, {**_gains(sc, gains), **noise}, ("dense", "modal"))
    print(f"N = {n} samples a case, {t_end:g} s each, 2 threads, best of {rounds} rounds")

    def run(name: str, engine: str, threads: int = 2, chunk: int = 64) -> pd.DataFrame:
        sc, space, _ = cases[name]
        return fq.sweep(
            sc, space, n=n, seed=seed, threads=threads, chunk_size=chunk,
            progress=False, engine=engine,
        )  # fmt: skip

    best: dict[tuple[str, str], float] = {}
    frames: dict[tuple[str, str], pd.DataFrame] = {}
    for _ in range(rounds):
        for name, (_, _, engines) in cases.items():
            for engine in engines:
                t0 = time.perf_counter()
                frames[(name, engine)] = run(name, engine)
                rate = n / (time.perf_counter() - t0)
                best[(name, engine)] = max(best.get((name, engine), 0.0), rate)
    base = best[("paper proposed", "modal")]
    for (name, engine), rate in best.items():
        counts = ", ".join(
            f"{s} {c}" for s, c in frames[(name, engine)]["status"].value_counts().items()
        )
        print(
            f"{name:15s} {engine:5s} {rate:8.1f} runs/s  ({rate / base:5.2f}x the paper's"
            f" modal; {counts})"
        )
    for name in ("rig pid", "rig proposed"):
        m, d = best[(name, "modal")], best[(name, "dense")]
        modal, dense = frames[(name, "modal")], frames[(name, "dense")]
        same = modal.equals(run(name, "modal", threads=1)) and modal.equals(
            run(name, "modal", chunk=17)
        )
        print(
            f"{name}: modal / dense {m / d:.2f}x; "
            f"modal frames identical (1 thread, chunks of 17): {same}"
        )
        diffs = [f"{m} {_spread(modal, dense, m):.1e}" for m in METRICS]
        equal = (modal["status"] == dense["status"]).all()
        print(f"    statuses equal {equal}; max |modal - dense| / max |dense|: " + ", ".join(diffs))
        # The same model on the dense path at a quarter of the step, for the
        # first samples: how far two numerics of these loops part anyway.
        sc, space, _ = cases[name]
        k = min(n, 20)
        fine_sc = sc.replace(dt=sc.dt / 4, stride=sc.stride * 4)
        # (A random design's first k samples do not depend on n.)
        fine = fq.sweep(fine_sc, space, n=k, seed=seed, threads=2, progress=False)
        print(
            f"    over the first {k}: max |x - dense at dt/4| / max |dense at dt/4|: "
            + "; ".join(
                f"{label} "
                + ", ".join(f"{m} {_spread(df.iloc[:k], fine.iloc[:k], m):.1e}" for m in METRICS)
                for label, df in (("dense", dense), ("modal", modal))
            )
        )


def _spread(a: pd.DataFrame, b: pd.DataFrame, metric: str) -> float:
    """max |a - b| / max |b| of a metric's column, ignoring NaN."""
    x, y = a[metric].to_numpy(float), b[metric].to_numpy(float)
    scale = np.nanmax(np.abs(y)) if np.isfinite(y).any() else 1.0
    with np.errstate(invalid="ignore"):
        return float(np.nanmax(np.abs(x - y)) / scale) if np.isfinite(x - y).any() else 0.0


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
