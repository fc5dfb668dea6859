"""The ``flexquant`` command line."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .config import Scenario


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .reproduce import reproduce

    start = time.perf_counter()
    bar = tqdm(total=5, desc="reproduce", unit="step", disable=args.quiet)

    def progress(stage: str) -> None:
        bar.set_postfix_str(stage)
        bar.update(1)

    res = reproduce(
        args.out,
        t_end=args.t_end,
        progress=progress,
        settle_band=args.settle_band,
        steady_window_s=args.steady_window,
    )
    bar.close()
    print(f"\nTable I (ours vs paper), written to {Path(args.out) / 'table1.md'}:")
    print(f"{'method':<9} {'metric':<24} {'ours':>11} {'paper':>9} {'rel.diff':>9}")
    for r in res["rows"]:
        paper = "N/A" if r["paper"] is None else f"{r['paper']:.4g}"
        rd = r["rel_diff"]
        rd_s = "" if rd != rd else f"{100 * rd:+.0f}%"
        print(f"{r['method']:<9} {r['metric']:<24} {r['ours']:>11.4g} {paper:>9} {rd_s:>9}")
    print(f"\n{len(res['files'])} files in {args.out} ({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from .config import Scenario
    from .simulate import simulate

    sc = Scenario.load(args.scenario)
    if args.t_end is not None:
        sc = sc.replace(t_end=args.t_end)
    res = simulate(sc)
    m = res.metrics() if sc.theta_d != 0 else {}
    print(f"{sc.name or args.scenario}: {res.n_steps} steps, t_end = {res.t[-1]:g} s")
    for k, v in m.items():
        print(f"  {k:<24} {v:.6g}")
    if args.out:
        out = Path(args.out)
        np.savez_compressed(
            out,
            **{k: getattr(res, k) for k in ("t", "theta", "theta_dot", "tip", "tau", "u_d", "v")},
            alpha=res.alpha,
            z=res.z,
            energy=res.energy,
        )
        print(f"wrote {out}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        fig, _, _ = res.plot()
        fig.savefig(args.plot, dpi=100)
        print(f"wrote {args.plot}")
    return 0


def _sweep_scenario(cfg: Mapping[str, Any], base: Path) -> Scenario:
    from . import scenarios
    from .config import Scenario
    from .errors import InvalidParameterError

    spec = cfg.get("scenario", "paper-proposed")
    if isinstance(spec, dict):
        sc = Scenario.from_dict(spec)
    elif isinstance(spec, str):
        preset, _, method = spec.partition("-")
        if preset in ("paper", "quanser") and method in scenarios.METHODS:
            sc = getattr(scenarios, preset)(method)
        else:
            path = Path(spec)
            if not path.is_absolute():
                path = base / path
            if not path.exists():
                raise InvalidParameterError(
                    f"invalid parameter `scenario` = {spec!r}: not a preset "
                    "(paper-METHOD, quanser-METHOD) nor an existing TOML file",
                    name="scenario",
                )
            sc = Scenario.load(path)
    else:
        raise InvalidParameterError(
            "invalid parameter `scenario`: a preset name, a TOML path or a [scenario] table",
            name="scenario",
        )
    overrides = cfg.get("overrides", {})
    if overrides:
        from .schema import set_paths

        sc = set_paths(sc, dict(overrides))
    return sc


def _cmd_sweep(args: argparse.Namespace) -> int:
    import tomllib

    from .errors import InvalidParameterError
    from .metrics import SETTLE_BAND, STEADY_WINDOW_S
    from .sweeps import DISTRIBUTIONS, save_parquet, sweep

    cfg_path = Path(args.config)
    cfg = tomllib.loads(cfg_path.read_text())
    known = {"scenario", "overrides", "space", "n", "seed", "method", "chunk_size", "threads",
             "settle_band", "steady_window_s", "certify"}  # fmt: skip
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise InvalidParameterError(
            f"invalid parameter `{unknown[0]}`: unknown sweep config key "
            f"(known: {', '.join(sorted(known))})",
            name=unknown[0],
        )
    sc = _sweep_scenario(cfg, cfg_path.parent)
    space = {}
    for path, spec in cfg.get("space", {}).items():
        if isinstance(spec, list) and spec and spec[0] in DISTRIBUTIONS:
            space[path] = tuple(spec)
        else:
            space[path] = spec
    client: Any = None  # a scheduler address, or the client of a local cluster
    cluster = None
    if args.scheduler:
        client = args.scheduler
    elif args.workers:
        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    start = time.perf_counter()
    try:
        df = sweep(
            sc,
            space,
            n=cfg.get("n"),
            seed=cfg.get("seed", 0),
            method=cfg.get("method", "random"),
            chunk_size=args.chunk_size or cfg.get("chunk_size", 64),
            client=client,
            threads=args.threads or cfg.get("threads"),
            progress=not args.quiet,
            settle_band=cfg.get("settle_band", SETTLE_BAND),
            steady_window_s=cfg.get("steady_window_s", STEADY_WINDOW_S),
            certify=cfg.get("certify", False),
        )
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    elapsed = time.perf_counter() - start
    save_parquet(df, args.out)
    print(f"{sc.name or 'scenario'}: {len(df)} samples in {elapsed:.1f} s, wrote {args.out}")
    counts = df["status"].value_counts()
    print("status: " + ", ".join(f"{k} {int(v)}" for k, v in counts.items()))
    ok = df[df["status"] == "ok"]
    if len(ok):
        from .sweeps import METRICS

        print(f"medians over {len(ok)} ok samples:")
        for k in METRICS:
            print(f"  {k:<24} {ok[k].median():.6g}")
    return 0


def _cmd_check_gains(args: argparse.Namespace) -> int:
    from .stability import check

    sc = _sweep_scenario({"scenario": args.scenario}, Path.cwd())
    sigmas = None
    if args.sigmas:
        try:
            sigmas = [float(v) for v in args.sigmas.split(",")]
        except ValueError:
            from .errors import InvalidParameterError

            raise InvalidParameterError(
                f"invalid parameter `sigmas` = {args.sigmas!r}: 7 comma-separated numbers > 0",
                name="sigmas",
            ) from None
    rep = check(sc, sigmas=sigmas, variant=args.variant, objective=args.objective)
    print(rep.table())
    if args.simulate:
        from .simulate import simulate

        cmp = rep.compare(simulate(sc), window_s=args.window)
        print(
            f"\nsimulated over the last {cmp['window_s']:g} s: "
            f"max |alpha| = {cmp['alpha_max']:.4g} m (bound {cmp['alpha_bound_window']:.4g}, "
            f"x{cmp['alpha_factor']:.3g}), max |theta_n| = {cmp['theta_n_max']:.4g} rad "
            f"(bound {cmp['theta_n_bound_window']:.4g}, x{cmp['theta_n_factor']:.3g})"
        )
    return 0 if rep.certified else 1


def build_parser() -> argparse.ArgumentParser:
    from .metrics import SETTLE_BAND, STEADY_WINDOW_S

    p = argparse.ArgumentParser(
        prog="flexquant",
        description=(
            "Simulate a flexible manipulator link under quantized, dead-zone boundary control "
            "(Zhao et al., IEEE TSMC 2023) and reproduce the paper's results."
        ),
        epilog="Run 'flexquant COMMAND --help' for the options of a command.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "reproduce",
        help="run the paper's four scenarios; write Table I and Figs. 3-11",
        description="Runs the paper's Section IV scenarios (no control, proposed, PID, "
        "adaptive) and writes table1.csv, table1.md and fig3..fig11 PNGs into --out.",
    )
    r.add_argument("--out", default="out", help="output folder (default: out)")
    r.add_argument("--t-end", type=float, default=None, help="horizon in s (default: 10)")
    r.add_argument(
        "--settle-band",
        type=float,
        default=SETTLE_BAND,
        help="settling band (default %(default)g)",
    )
    r.add_argument(
        "--steady-window",
        type=float,
        default=STEADY_WINDOW_S,
        help="steady-state window in s (default %(default)g)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser(
        "simulate",
        help="run one scenario from a TOML file",
        description="Runs the scenario in SCENARIO.toml (write one with "
        "flexquant.scenarios.paper('pid').save('pid.toml')) and prints its metrics.",
    )
    s.add_argument("scenario", help="scenario TOML file")
    s.add_argument("--t-end", type=float, default=None, help="override the horizon [s]")
    s.add_argument("--out", default=None, help="write the trajectory to this .npz file")
    s.add_argument("--plot", default=None, help="write a hub angle / tip plot to this PNG")
    s.set_defaults(func=_cmd_simulate)

    w = sub.add_parser(
        "sweep",
        help="Monte Carlo / grid sweep of a scenario's parameters into a Parquet file",
        description="Runs the sweep described in CONFIG.toml: `scenario` (a preset such as "
        "'paper-proposed', a scenario TOML path or a [scenario] table), optional [overrides] "
        "(dotted path = value), `n`, `seed`, `method` ('random' or 'lhs') and a [space] table, "
        'e.g. "controller.kp" = ["uniform", 10, 30] (a distribution) or '
        '"controller.kd" = [2.0, 5.0, 8.0] (a grid axis). Prints status counts and medians.',
    )
    w.add_argument("config", help="sweep TOML file")
    w.add_argument("--out", required=True, help="results Parquet file")
    w.add_argument("--workers", type=int, default=None, help="run on a local dask cluster")
    w.add_argument("--scheduler", default=None, help="dask scheduler address")
    w.add_argument("--threads", type=int, default=None, help="threads per batch")
    w.add_argument("--chunk-size", type=int, default=None, help="configs per batch (default 64)")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)

    c = sub.add_parser(
        "check-gains",
        help="evaluate the stability conditions of Theorem 1 for a scenario's gains",
        description="Evaluates zeta_1..zeta_9, chi_1, gamma, epsilon and the ultimate bounds "
        "(29)-(30) for the proposed controller of SCENARIO (a TOML file, or a preset such as "
        "'paper-proposed'), "
        "searching sigma_1..sigma_7 unless --sigmas is given. Exits 0 when certified, 1 when not.",
    )
    c.add_argument(
        "scenario", help="scenario TOML file or a preset (paper-proposed, quanser-proposed)"
    )
    c.add_argument("--sigmas", default=None, help="sigma_1..sigma_7, comma separated")
    c.add_argument(
        "--variant",
        choices=("corrected", "paper"),
        default="corrected",
        help="re-derived proof (default) or the printed formulas",
    )
    c.add_argument(
        "--objective",
        choices=("bound", "rate"),
        default="bound",
        help="sigma search: smallest ultimate bound (default) or largest gamma",
    )
    c.add_argument(
        "--simulate", action="store_true", help="also simulate and compare with the bounds"
    )
    c.add_argument("--window", type=float, default=2.0, help="comparison window [s] (default 2)")
    c.set_defaults(func=_cmd_check_gains)
    return p


def main(argv: list[str] | None = None) -> int:
    from .errors import FlexquantError

    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (FlexquantError, FileNotFoundError) as e:
        print(f"flexquant: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
