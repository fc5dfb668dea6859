"""Work-precision study: wall time against tip-trajectory error, all methods in one run.

Methods (all on the paper's plant, disturbance and initial shape, 10 s horizon,
uncontrolled and PID on the ideal actuator chain, tau = u):

* flexquant, implicit (trapezoidal) scheme on Hermite cubic elements (the
  default discretisation), over element counts N and steps dt;
* flexquant, implicit scheme on finite differences, over grids N and steps dt;
* flexquant FD implicit + Richardson extrapolation in h, (4 tip_2N - tip_N) / 3
  from two runs (a post-processing of flexquant runs, not a flexquant feature:
  it measures what a fourth-order-in-h option would buy);
* flexquant, explicit (central differences, FD) at 0.9 of its stability limit;
* the NumPy reference (``numpy_reference.simulate_numpy``, the same central
  differences written as a Python user would);
* ``scipy.integrate.solve_ivp(method="BDF")`` on the same semi-discrete
  system in first-order form with its exact sparse Jacobian.

The NumPy and solve_ivp runs discretise in space with the same finite
differences as flexquant's FD option (they are independent implementations of
that semi-discrete system).

Error: RMS over the 1 ms recording grid of tip - tip_ref, divided by
max |tip_ref|, against a reference: flexquant implicit on 64 Hermite elements
at dt = 2.5e-6 s, with the changes from halving N and doubling dt printed and
written out (see ``reference``). The finite differences cannot give a
reference converged to 0.1% at any affordable grid (benches/README.md).

solve_ivp is far too slow to run the full 10 s at the grids that matter (it
resolves the persistent, lightly damped high grid modes the initial shape
excites), so by default it runs ``--ivp-horizon`` seconds; its 10 s time is
that cost scaled by 10 s / horizon (its cost per simulated second is steady,
checked in the output) and its error is that of the same semi-discrete system,
i.e. flexquant implicit at the same N with dt = 1e-5, whose distance to the
BDF solution over the measured horizon is reported beside it. Such points are
marked "est." in the table and hollow in the plot. ``--ivp-validate`` also
runs one BDF case over the full horizon to check the estimate.

Run:  python benches/work_precision.py [--quick] [--out DIR]
Writes DIR/table.md, DIR/results.json and benches/work_precision.png.
The reference is cached in DIR (default target/work_precision).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import flexquant as fq
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy_reference as nr  # noqa: E402

T_END = 10.0
RECORD = 1e-3  # recording interval of every method [s]
SCENARIOS = ("none", "pid")
TARGET = 0.01  # the 1% accuracy
# Reference: flexquant implicit at two levels (h, tau) of grid spacing and
# step, each extrapolated in h^2 and tau^2 (Richardson); the finer level is the
# reference and the change between the levels its convergence check.
REF_LEVELS = {"full": ((64, 2.5e-6), (32, 5e-6)), "quick": ((32, 5e-6), (16, 1e-5))}
FD = "finite_difference"
HERMITE = "hermite"


@dataclass
class Point:
    method: str
    scenario: str
    n: int
    setting: str  # dt or rtol
    steps: int
    wall: float  # seconds for the 10 s run
    err: float  # relative RMS tip error
    estimated: bool = False
    note: str = ""
    extra: dict = field(default_factory=dict)


# ----------------------------------------------------------------- helpers


def scenario(ctl: str, n: int, dt: float, scheme: str = "implicit", disc: str = FD) -> fq.Scenario:
    """The paper's scenario on the ideal chain, recording the tip every 1 ms."""
    stride = round(RECORD / dt)
    if abs(stride * dt - RECORD) > 1e-9 * RECORD:
        raise ValueError(f"dt = {dt} does not divide the recording interval")
    return fq.scenarios.paper(ctl).replace(
        quantizer=None,
        dead_zone=None,
        n_nodes=n,
        dt=dt,
        t_end=T_END,
        stride=stride,
        scheme=scheme,
        discretization=disc,
        store_profile=False,
    )


def timed_simulate(sc: fq.Scenario, repeats: int = 3) -> tuple[np.ndarray, float]:
    """Tip trajectory and the best wall time of up to `repeats` runs (one if slow)."""
    best = math.inf
    tip = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = fq.simulate(sc)
        best = min(best, time.perf_counter() - t0)
        tip = res.tip
        if best > 1.0:
            break
    return tip, best


def rel_rms(tip: np.ndarray, ref: np.ndarray) -> float:
    if tip.shape != ref.shape:
        raise ValueError(f"trajectory shapes differ: {tip.shape} vs {ref.shape}")
    return float(np.sqrt(np.mean((tip - ref) ** 2)) / np.max(np.abs(ref)))


def explicit_dt(n: int) -> float:
    """0.9 of the explicit limit, rounded down to divide the recording interval."""
    return RECORD / math.ceil(RECORD / (0.9 * fq.explicit_dt_max(n_nodes=n, discretization=FD)))


def log(msg: str) -> None:
    print(msg, flush=True)


# --------------------------------------------------------------- reference


def reference(ctl: str, cache: Path, quick: bool) -> tuple[np.ndarray, list[dict]]:
    """Converged tip trajectory and its refinement table (cached in `cache`).

    The reference is the finest run u(N, dt) of the first level. Its checks:
    the change from u(N/2, dt) and from u(N, 2 dt), and the same at the second
    (coarser) level. Also reported, as a diagnostic, the Richardson value
    (5 u(N, dt) - u(N/2, dt) - u(N, 2 dt)) / 3 of each level: if the errors were
    in the asymptotic h^2 + dt^2 regime the two would agree far better than the
    raw runs do (they do not: see benches/README.md).
    """
    levels = REF_LEVELS["quick" if quick else "full"]
    path = cache / f"reference_{ctl}{'_quick' if quick else ''}.npz"
    key = json.dumps({"levels": levels, "t_end": T_END, "record": RECORD, "v": 4, "disc": HERMITE})
    if path.exists():
        data = np.load(path, allow_pickle=False)
        if str(data["key"]) == key:
            return data["tip"], json.loads(str(data["table"]))
    runs: dict[tuple[int, float], np.ndarray] = {}
    rows = []

    def run(n: int, dt: float) -> np.ndarray:
        if (n, dt) not in runs:
            tip, wall = timed_simulate(scenario(ctl, n, dt, disc=HERMITE), repeats=1)
            runs[(n, dt)] = tip
            rows.append({"what": f"run N={n}, dt={dt:g}", "wall": wall})
            log(f"  reference {ctl}: N = {n}, dt = {dt:g}: {wall:.1f} s")
        return runs[(n, dt)]

    extrapolated = []
    for n, dt in levels:
        a, b, c = run(n, dt), run(n // 2, dt), run(n, 2 * dt)
        rows.append({"what": f"u({n}, {dt:g}) vs u({n // 2}, {dt:g})", "change": rel_rms(a, b)})
        rows.append({"what": f"u({n}, {dt:g}) vs u({n}, {2 * dt:g})", "change": rel_rms(a, c)})
        extrapolated.append((5.0 * a - b - c) / 3.0)
    (n0, dt0), (n1, dt1) = levels
    rows.append(
        {
            "what": f"u({n0}, {dt0:g}) vs u({n1}, {dt1:g})",
            "change": rel_rms(runs[(n0, dt0)], runs[(n1, dt1)]),
        }
    )
    rows.append(
        {
            "what": "Richardson values of the two levels (diagnostic)",
            "change": rel_rms(extrapolated[0], extrapolated[1]),
        }
    )
    for r in rows:
        if "change" in r:
            log(f"  reference {ctl}: {r['what']}: {100 * r['change']:.3f}%")
    ref = runs[(n0, dt0)]
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(
        path,
        tip=ref,
        key=key,
        table=json.dumps(rows),
        **{f"run_{n}_{dt:g}": tip for (n, dt), tip in runs.items()},
    )
    return ref, rows


# ----------------------------------------------------------------- methods


def run_flexquant(ctl: str, ref: np.ndarray, quick: bool) -> list[Point]:
    pts = []
    herm = [(n, 1e-4) for n in (4, 8, 16, 32)]
    herm += [(n, dt) for n in (8, 16) for dt in (2e-4, 5e-4)] + [(16, 5e-5)]
    for n, dt in herm:
        tip, wall = timed_simulate(scenario(ctl, n, dt, disc=HERMITE))
        pts.append(
            Point("flexquant implicit Hermite", ctl, n, f"dt={dt:g}", round(T_END / dt), wall,
                  rel_rms(tip, ref))
        )  # fmt: skip
        log(f"  flexquant Hermite {ctl} N={n} dt={dt:g}: {wall:.3f} s, err {pts[-1].err:.2e}")
    # The exact step (matrix exponential): no time-step error in the plant,
    # a dense O(N^2) product per step.
    for n, dt in [(8, 1e-3), (16, 1e-3), (16, 5e-4), (16, 2e-4), (32, 1e-3), (32, 5e-4)]:
        tip, wall = timed_simulate(scenario(ctl, n, dt, "exponential", disc=HERMITE))
        pts.append(
            Point("flexquant exponential Hermite", ctl, n, f"dt={dt:g}", round(T_END / dt), wall,
                  rel_rms(tip, ref))
        )  # fmt: skip
        log(f"  flexquant exponential {ctl} N={n} dt={dt:g}: {wall:.3f} s, err {pts[-1].err:.2e}")
    grids = (32, 64, 128, 256) if quick else (32, 64, 128, 256, 512)
    cases = [(n, 1e-4) for n in grids]
    cases += [(n, dt) for n in (64, 128, 256) for dt in (2e-4, 5e-4)]
    tips = {}
    for n, dt in cases:
        tip, wall = timed_simulate(scenario(ctl, n, dt))
        tips[(n, dt)] = (tip, wall)
        pts.append(
            Point(
                "flexquant implicit FD",
                ctl,
                n,
                f"dt={dt:g}",
                round(T_END / dt),
                wall,
                rel_rms(tip, ref),
            )
        )
        log(f"  flexquant FD implicit {ctl} N={n} dt={dt:g}: {wall:.3f} s, err {pts[-1].err:.2e}")
    # Richardson in h from pairs (N, 2N) at the same dt: the h^2 term cancels.
    for (n, dt), (tip, wall) in sorted(tips.items()):
        if (2 * n, dt) in tips:
            tip2, wall2 = tips[(2 * n, dt)]
            rich = (4.0 * tip2 - tip) / 3.0
            pts.append(
                Point(
                    "flexquant implicit FD + Richardson(N, 2N)",
                    ctl,
                    n,
                    f"dt={dt:g}",
                    round(T_END / dt) * 3,
                    wall + wall2,
                    rel_rms(rich, ref),
                )
            )
    for n in (32, 64, 128) if quick else (32, 64, 128, 256):
        dt = explicit_dt(n)
        tip, wall = timed_simulate(scenario(ctl, n, dt, "explicit"))
        pts.append(
            Point(
                "flexquant explicit FD",
                ctl,
                n,
                f"dt={dt:.3g}",
                round(T_END / dt),
                wall,
                rel_rms(tip, ref),
            )
        )
        log(f"  flexquant explicit {ctl} N={n} dt={dt:.3g}: {wall:.3f} s, err {pts[-1].err:.2e}")
    return pts


def run_numpy(ctl: str, ref: np.ndarray, quick: bool) -> list[Point]:
    pts = []
    for n in (16, 32, 64) if quick else (16, 32, 64, 128):
        dt = explicit_dt(n)
        tr = nr.simulate_numpy(n, dt, T_END, RECORD, controller=ctl)
        pts.append(
            Point("NumPy central differences", ctl, n, f"dt={dt:.3g}", tr.n_steps, tr.wall,
                  rel_rms(tr.tip, ref))
        )  # fmt: skip
        log(f"  numpy {ctl} N={n} dt={dt:.3g}: {tr.wall:.1f} s, err {pts[-1].err:.2e}")
    return pts


def run_solve_ivp(
    ctl: str, ref: np.ndarray, quick: bool, horizon: float, validate: bool
) -> list[Point]:
    pts = []
    cases = [(16, 1e-3), (32, 1e-3), (32, 1e-6), (64, 1e-3)]
    if not quick:
        cases += [(128, 1e-3)]
    semi = {}  # error and trajectory of the semi-discrete system, per N
    for n, rtol in cases:
        if n not in semi:
            sc = scenario(ctl, n, 1e-5)
            res = fq.simulate(sc)
            semi[n] = (rel_rms(res.tip, ref), res.tip)
        err_semi, tip_semi = semi[n]
        # The 128-grid case costs minutes per simulated second: a shorter horizon.
        hz = horizon if n < 128 else min(horizon, 0.1)
        tr = nr.simulate_solve_ivp(n, rtol, t_end=hz, record_every=RECORD, controller=ctl)
        k = len(tr.tip)
        dev = rel_rms(tr.tip, tip_semi[:k]) if k > 1 else math.nan
        pts.append(
            Point(
                "scipy solve_ivp BDF",
                ctl,
                n,
                f"rtol={rtol:g}",
                round(tr.n_steps * T_END / hz),
                tr.wall * T_END / hz,
                err_semi,
                estimated=True,
                note=f"{hz:g} s run x{T_END / hz:g}; BDF vs same system over it {dev:.1e}",
                extra={"horizon": hz, "wall_horizon": tr.wall, "dev": dev},
            )
        )
        log(f"  solve_ivp {ctl} N={n} rtol={rtol:g}: {tr.wall:.1f} s for {hz:g} s, dev {dev:.1e}")
    if validate:
        n, rtol = 16, 1e-3
        tr = nr.simulate_solve_ivp(n, rtol, t_end=T_END, record_every=RECORD, controller=ctl)
        est = next(p for p in pts if p.n == n and p.setting == f"rtol={rtol:g}")
        pts.append(
            Point("scipy solve_ivp BDF", ctl, n, f"rtol={rtol:g}", tr.n_steps, tr.wall,
                  rel_rms(tr.tip, ref), note=f"full 10 s run (estimate: {est.wall:.1f} s, "
                  f"err {est.err:.2e})")
        )  # fmt: skip
        log(f"  solve_ivp {ctl} full 10 s N={n}: {tr.wall:.1f} s, err {pts[-1].err:.2e}")
    return pts


# ---------------------------------------------------------------- analysis


def pareto(points: list[Point]) -> list[Point]:
    """Points not beaten in both time and error by another point, by time."""
    pts = sorted(points, key=lambda p: (p.wall, p.err))
    front, best = [], math.inf
    for p in pts:
        if p.err < best:
            front.append(p)
            best = p.err
    return front


def time_at(points: list[Point], target: float = TARGET) -> tuple[float, str]:
    """Wall time at which the method's Pareto front reaches `target` error:
    log-log interpolation between the bracketing points, or extrapolation
    from the last two points when none is that accurate."""
    front = pareto(points)
    for a, b in zip(front, front[1:], strict=False):
        if a.err > target >= b.err:
            s = (math.log(target) - math.log(a.err)) / (math.log(b.err) - math.log(a.err))
            return math.exp(math.log(a.wall) + s * (math.log(b.wall) - math.log(a.wall))), (
                "interpolated"
            )
    if front and front[0].err <= target:
        return front[0].wall, "measured (cheapest point)"
    if len(front) >= 2:
        a, b = front[-2], front[-1]
        s = (math.log(target) - math.log(a.err)) / (math.log(b.err) - math.log(a.err))
        return math.exp(math.log(a.wall) + s * (math.log(b.wall) - math.log(a.wall))), (
            "extrapolated"
        )
    return math.nan, "no data"


def table(points: list[Point]) -> str:
    lines = [
        "| scenario | method | N | dt / rtol | steps (fn evals) | wall [s] | tip RMS error |",
        "|---|---|---|---|---|---|---|",
    ]
    for p in points:
        mark = " (est.)" if p.estimated else ""
        lines.append(
            f"| {p.scenario} | {p.method} | {p.n} | {p.setting} | {p.steps:.3g} | "
            f"{p.wall:.3g}{mark} | {100 * p.err:.3g}%{mark} |"
        )
    return "\n".join(lines)


def plot(points: list[Point], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(p.method for p in points))
    colors = dict(zip(methods, plt.rcParams["axes.prop_cycle"].by_key()["color"], strict=False))
    fig, axes = plt.subplots(1, len(SCENARIOS), figsize=(12, 5), sharey=True)
    for ax, ctl in zip(axes, SCENARIOS, strict=True):
        for m in methods:
            pts = [
                p for p in points if p.method == m and p.scenario == ctl and "full" not in p.note
            ]
            if not pts:
                continue
            front = pareto(pts)
            ax.plot([100 * p.err for p in front], [p.wall for p in front], "-", color=colors[m],
                    label=m)  # fmt: skip
            for p in pts:
                ax.plot(100 * p.err, p.wall, "o", color=colors[m],
                        mfc="none" if p.estimated else colors[m])  # fmt: skip
        ax.axvline(100 * TARGET, color="k", ls="--", lw=1)
        ax.text(100 * TARGET, ax.get_ylim()[1], " 1%", va="top")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("tip RMS error / max |tip| [%]")
        ax.set_title({"none": "uncontrolled", "pid": "PID (ideal chain)"}[ctl])
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("wall time of one 10 s run [s]")
    axes[-1].legend(fontsize=8, loc="upper right")
    fig.suptitle(
        "Work-precision, paper plant, 10 s (hollow: solve_ivp time scaled from a short run)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -------------------------------------------------------------------- main


def presets(quick: bool) -> list[dict]:
    """The paper presets as shipped (chain included): the first run's time
    (it sets up the step's operators) and the best of five later ones, beside
    the default `flexquant.simulate` run timed in the same process; the tip
    error against the same model converged in time (dt = 1e-4 s) and against
    64 elements at the preset's dt."""
    rows = []
    default = fq.Scenario()
    default_wall = timed_simulate(default, repeats=3)[1]
    for ctl in ("none", "pid", "adaptive", "proposed"):
        sc = fq.scenarios.paper(ctl).replace(store_profile=False)
        t0 = time.perf_counter()
        res = fq.simulate(sc)
        first = time.perf_counter() - t0
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            fq.simulate(sc)
            best = min(best, time.perf_counter() - t0)
        conv = fq.simulate(sc.replace(dt=1e-4, stride=round(sc.dt / 1e-4) * sc.stride))
        fine_n = 32 if quick else 64
        fine = fq.simulate(sc.replace(n_nodes=fine_n, discretization=HERMITE))
        rows.append(
            {
                "preset": ctl,
                "N": sc.n_nodes,
                "scheme": sc.scheme,
                "dt": sc.dt,
                "steps": res.n_steps,
                "wall_first": first,
                "wall": best,
                "default_wall": default_wall,
                "us_per_step": 1e6 * best / res.n_steps,
                "err_vs_converged": rel_rms(res.tip, conv.tip),
                "fine_N": fine_n,
                "err_vs_fine": rel_rms(res.tip, fine.tip),
            }
        )
        r = rows[-1]
        log(f"  preset {ctl}: first {first * 1e3:.1f} ms, best {best * 1e3:.1f} ms "
            f"(default run {default_wall * 1e3:.1f} ms), err vs dt=1e-4 "
            f"{r['err_vs_converged']:.2e}, vs N={fine_n} {r['err_vs_fine']:.2e}")  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer grids, cheaper reference (~4 min)")
    ap.add_argument("--out", type=Path, default=Path("target/work_precision"))
    ap.add_argument("--plot", type=Path, default=Path(__file__).with_name("work_precision.png"))
    ap.add_argument("--ivp-horizon", type=float, default=0.5,
                    help="simulated seconds of each solve_ivp run (default 0.5)")  # fmt: skip
    ap.add_argument("--ivp-validate", action="store_true",
                    help="also one full 10 s solve_ivp run at N = 16 per scenario")  # fmt: skip
    ap.add_argument("--no-presets", action="store_true", help="skip the paper-preset timings")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    log("Reference (flexquant implicit, Hermite elements, refined):")
    refs, ref_tables = {}, {}
    for ctl in SCENARIOS:
        refs[ctl], ref_tables[ctl] = reference(ctl, args.out, args.quick)

    # Agreement checks: the NumPy stepper against flexquant's explicit scheme
    # (same scheme, so rounding), and explicit against implicit (time error).
    log("Agreement checks (N = 32, full horizon):")
    checks = {}
    for ctl in SCENARIOS:
        dt = explicit_dt(32)
        tr = nr.simulate_numpy(32, dt, T_END, RECORD, controller=ctl)
        ex = fq.simulate(scenario(ctl, 32, dt, "explicit")).tip
        im = fq.simulate(scenario(ctl, 32, 1e-5)).tip
        checks[ctl] = {
            "numpy_vs_explicit": rel_rms(tr.tip, ex),
            "explicit_vs_implicit_dt1e-5": rel_rms(ex, im),
        }
        log(f"  {ctl}: {checks[ctl]}")

    points: list[Point] = []
    for ctl in SCENARIOS:
        log(f"Scenario {ctl}:")
        points += run_flexquant(ctl, refs[ctl], args.quick)
        points += run_numpy(ctl, refs[ctl], args.quick)
        points += run_solve_ivp(ctl, refs[ctl], args.quick, args.ivp_horizon, args.ivp_validate)

    ratios = {}
    for ctl in SCENARIOS:
        by_method = {}
        for p in points:
            if p.scenario == ctl and "full" not in p.note:
                by_method.setdefault(p.method, []).append(p)
        ratios[ctl] = {m: time_at(pts) for m, pts in by_method.items()}

    preset_rows = [] if args.no_presets else presets(args.quick)

    md = ["## Reference refinement", ""]
    md.append("| scenario | run or comparison | RMS change / wall |")
    md.append("|---|---|---|")
    for ctl in SCENARIOS:
        for r in ref_tables[ctl]:
            val = f"{100 * r['change']:.3f}%" if "change" in r else f"{r['wall']:.3g} s"
            md.append(f"| {ctl} | {r['what']} | {val} |")
    md += ["", "## Agreement checks", "", json.dumps(checks, indent=1), "", "## Points", ""]
    md.append(table(points))
    md += ["", "## Time to 1% tip RMS error", ""]
    md.append("| scenario | method | wall at 1% [s] | how | time / flexquant default's |")
    md.append("|---|---|---|---|---|")
    for ctl in SCENARIOS:
        base = ratios[ctl]["flexquant implicit Hermite"][0]
        for m, (w, how) in ratios[ctl].items():
            md.append(f"| {ctl} | {m} | {w:.3g} | {how} | {w / base:.3g}x |")
    if preset_rows:
        md += ["", "## Paper presets as shipped", ""]
        md.append(
            "| preset | N | scheme | dt | steps | first run [ms] | best of 5 [ms] "
            "| default run, same process [ms] | tip RMS vs dt = 1e-4 | tip RMS vs N_fine |"
        )
        md.append("|---|---|---|---|---|---|---|---|---|---|")
        for r in preset_rows:
            md.append(
                f"| {r['preset']} | {r['N']} | {r['scheme']} | {r['dt']:g} | {r['steps']} | "
                f"{1e3 * r['wall_first']:.3g} | {1e3 * r['wall']:.3g} | "
                f"{1e3 * r['default_wall']:.3g} | {100 * r['err_vs_converged']:.3g}% | "
                f"{100 * r['err_vs_fine']:.3g}% (N={r['fine_N']}) |"
            )
    text = "\n".join(md) + "\n"
    (args.out / "table.md").write_text(text)
    (args.out / "results.json").write_text(
        json.dumps(
            {
                "points": [asdict(p) for p in points],
                "reference": ref_tables,
                "checks": checks,
                "ratios": ratios,
                "presets": preset_rows,
            },
            indent=1,
        )
    )
    plot(points, args.plot)
    print(text)
    log(f"wrote {args.out / 'table.md'}, {args.out / 'results.json'}, {args.plot}")


if __name__ == "__main__":
    main()
