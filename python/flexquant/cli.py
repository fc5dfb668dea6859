"""The ``flexquant`` command line.

Every failure is one line on stderr, ``flexquant: error: ...``, and an exit
code that says its kind (``--debug`` adds the traceback):

====  ==========================================================================
0     success
1     ``check-gains``: the gains are not certified
2     usage and input errors: an option, an input file that cannot be read or
      is not a valid TOML scenario or sweep config, an invalid parameter, an
      output path that cannot be a file (a folder, a missing folder, an
      image suffix matplotlib cannot write)
3     an output could not be written (permissions, disk full, file size limit);
      the previous file, if any, is left as it was
4     a run failed: diverged, a controller failed
5     the dask scheduler could not be reached, or a local cluster not started
70    an internal error (a bug; please report it with the ``--debug`` output)
130   interrupted (Ctrl-C); ``sweep`` first writes the samples that finished
====  ==========================================================================
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
import time
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TypeVar

from . import io
from .files import why as _why

if TYPE_CHECKING:
    import pandas as pd
    from distributed import Client

    from .sweeps import SweepSpec
    from .twolink import TwoLinkScenario

#: A model a command runs (:class:`Scenario` or :class:`TwoLinkScenario`).
S = TypeVar("S")
#: The laws ``flexquant two-link`` runs the preset with unless told.
DEFAULT_METHODS = "proposed,pid,adaptive"

EXIT_OK = 0
EXIT_NOT_CERTIFIED = 1
EXIT_USAGE = 2
EXIT_OUTPUT = 3
EXIT_RUN = 4
EXIT_SCHEDULER = 5
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130

#: Seconds ``sweep --scheduler`` waits for the scheduler (default of --connect-timeout).
CONNECT_TIMEOUT_S = 5.0


class CliError(Exception):
    """A failure the command line reports as one line with its exit code."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def _read_scenario(path: str | Path, kind: type[S]) -> S:
    """A preset (FAMILY-METHOD) or a scenario file of the model ``kind``
    (:class:`Scenario`, :class:`TwoLinkScenario`), an unreadable one or one
    of the other model reported as an input error."""
    from .errors import ConfigFileError, InvalidParameterError
    from .scenarios import load, named, names
    from .twolink import TwoLinkScenario

    preset = named(str(path))
    if preset is None:
        if not Path(path).exists():
            raise CliError(
                EXIT_USAGE,
                f"{str(path)!r} is neither a scenario file nor a preset ({names()})",
            )
        try:
            preset = load(path)
        except OSError as e:
            raise CliError(EXIT_USAGE, f"cannot read scenario file {str(path)!r}: {_why(e)}") from e
        except (ConfigFileError, InvalidParameterError) as e:
            raise CliError(EXIT_USAGE, f"scenario file {str(path)!r}: {e}") from e
    if isinstance(preset, kind):
        return preset
    if isinstance(preset, TwoLinkScenario):
        hint = f"run it with `flexquant two-link --scenario {path}` or sweep it"
        raise CliError(EXIT_USAGE, f"{str(path)!r} is the two-link arm: {hint}")
    raise CliError(
        EXIT_USAGE, f"{str(path)!r} is a single link: run it with `flexquant simulate {path}`"
    )


def _output_file(option: str, path: str | Path) -> Path:
    """The path of an output file, refused before anything runs when it
    cannot be one: an empty name, an existing folder, a link, a device or a
    pipe, or in a folder that does not exist or cannot be written."""
    from .files import writable_target

    text = str(path)
    if not text:
        raise CliError(EXIT_USAGE, f"{option} '' is empty; give a file name")
    out = Path(text)
    if out.is_dir() or text.endswith(("/", os.sep)):
        raise CliError(EXIT_USAGE, f"{option} {text!r} is a folder; give a file name")
    parent = out.parent
    if not parent.is_dir():
        raise CliError(EXIT_USAGE, f"{option} {text!r}: the folder {str(parent)!r} does not exist")
    try:
        writable_target(out)
    except OSError as e:
        raise CliError(EXIT_USAGE, f"{option} {text!r} {e.strerror}") from e
    if not os.access(parent, os.W_OK):
        raise CliError(EXIT_USAGE, f"{option} {text!r}: the folder {str(parent)!r} is not writable")
    return out


@contextlib.contextmanager
def _writing(path: str | Path) -> Iterator[None]:
    """Reports a failed write of ``path`` as an output error."""
    try:
        yield
    except OSError as e:
        raise CliError(EXIT_OUTPUT, f"cannot write {str(path)!r}: {_why(e)}") from e


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .reproduce import reproduce

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(EXIT_USAGE, f"--out {args.out!r} is an existing file; give a folder")
    start = time.perf_counter()
    bar = tqdm(total=12, desc="reproduce", unit="step", disable=args.quiet)

    def progress(stage: str) -> None:
        bar.set_postfix_str(stage)
        bar.update(1)

    try:
        res = reproduce(
            args.out,
            t_end=args.t_end,
            progress=progress,
            settle_band=args.settle_band,
            steady_window_s=args.steady_window,
        )
    except OSError as e:
        bar.close()
        # The file it failed on (flexquant's writer names the file, not its temporary).
        where = e.filename if isinstance(e.filename, str) else str(args.out)
        raise CliError(EXIT_OUTPUT, f"cannot write {where!r}: {_why(e)}") from e
    bar.close()
    print(f"\nTable I (ours vs paper), written to {Path(args.out) / 'table1.md'}:")
    print(f"{'method':<9} {'metric':<24} {'ours':>11} {'paper':>9} {'rel.diff':>9}")
    for r in res["rows"]:
        paper = "N/A" if r["paper"] is None else f"{r['paper']:.4g}"
        rd = r["rel_diff"]
        rd_s = "" if rd != rd else f"{100 * rd:+.0f}%"
        print(f"{r['method']:<9} {r['metric']:<24} {r['ours']:>11.4g} {paper:>9} {rd_s:>9}")
    print(f"\nTable II (rig model vs experiment), written to {Path(args.out) / 'table2.md'}:")
    for r in res["rows2"]:
        paper = "N/A" if r["paper"] is None else f"{r['paper']:.4g}"
        rd = r["rel_diff"]
        rd_s = "" if rd != rd else f"{100 * rd:+.0f}%"
        print(f"{r['method']:<9} {r['metric']:<24} {r['ours']:>11.4g} {paper:>9} {rd_s:>9}")
    print(f"\n{len(res['files'])} files in {args.out} ({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_two_link(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from . import scenarios
    from .reproduce import TWO_LINK_COLUMNS, check_methods, two_link
    from .twolink import TwoLinkScenario

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise CliError(EXIT_USAGE, f"--out {args.out!r} is an existing file; give a folder")
    arms: dict[str, TwoLinkScenario] | None = None
    if args.scenario is not None:
        if args.methods is not None:
            raise CliError(EXIT_USAGE, "give --methods or --scenario, not both")
        arm = _read_scenario(args.scenario, TwoLinkScenario)
        arms = {arm.name or Path(args.scenario).stem: arm}
        first = arm
    else:
        given = (args.methods or DEFAULT_METHODS).split(",")
        methods = tuple(m.strip() for m in given if m.strip())
        check_methods(methods)
        first = scenarios.two_link(methods[0])
    if args.t_end is not None:  # refused before any run
        first.replace(t_end=args.t_end).validate()
    start = time.perf_counter()
    runs = len(arms) if arms is not None else len(methods)
    bar = tqdm(total=runs + 1, desc="two-link", unit="step", disable=args.quiet)

    def progress(stage: str) -> None:
        bar.set_postfix_str(stage)
        bar.update(1)

    try:
        if arms is not None:
            res = two_link(args.out, arms=arms, t_end=args.t_end, progress=progress)
        else:
            res = two_link(args.out, methods=methods, t_end=args.t_end, progress=progress)
    except OSError as e:
        where = e.filename if isinstance(e.filename, str) else str(args.out)
        raise CliError(EXIT_OUTPUT, f"cannot write {where!r}: {_why(e)}") from e
    finally:
        bar.close()
    print(f"\nThe two-link arm, written to {Path(args.out) / 'two_link.md'}:")
    width = max(9, *(len(r["method"]) for r in res["rows"]))
    print(f"{'run':<{width}} " + " ".join(f"{k:>16}" for k, _ in TWO_LINK_COLUMNS))
    for r in res["rows"]:
        cells = " ".join(f"{r[k]:>16.4g}" for k, _ in TWO_LINK_COLUMNS)
        print(f"{r['method']:<{width}} {cells}")
    print(f"\n{len(res['files'])} files in {args.out} ({time.perf_counter() - start:.1f} s)")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .config import Scenario
    from .files import figure_format
    from .simulate import simulate

    # Every output name is checked before the run: a run is never lost to one.
    out = None
    if args.out is not None:
        out = _output_file("--out", args.out)
        if not out.suffix:  # numpy's convention; the name printed is the one written
            out = out.with_name(out.name + ".npz")
        io.RESULTS.check(out, "--out")
    if args.plot is not None:
        _output_file("--plot", args.plot)
        figure_format(args.plot, "--plot")
    if args.animate is not None:
        _output_file("--animate", args.animate)
        io.ANIMATIONS.check(args.animate, "--animate")
    sc = _read_scenario(args.scenario, Scenario)
    if args.t_end is not None:
        sc = sc.replace(t_end=args.t_end)
    if args.animate and not sc.store_profile:
        from .errors import invalid

        raise invalid("store_profile", "false", "--animate needs the deflection profile stored")
    res = simulate(sc)
    print(f"{sc.name or args.scenario}: {res.n_steps} steps, t_end = {res.t[-1]:g} s")
    _print_metrics(res.metrics(), sc.theta_d, float(res.theta[0]))
    if out is not None:
        with _writing(out):
            res.save(out)
        print(f"wrote {out}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from .files import save_figure

        fig, _, _ = res.plot()
        with _writing(args.plot):
            save_figure(fig, args.plot)
        print(f"wrote {args.plot}")
    if args.animate:
        with _writing(args.animate):
            res.animate(args.animate)
        print(f"wrote {args.animate}")
    return 0


def _print_metrics(m: Mapping[str, Any], theta_d: float, theta0: float) -> None:
    """The Table I metrics, the angle ones with what they are relative to
    (flexquant.metrics): the step, or the largest error of a run without one."""
    import math

    from .metrics import TABLE1_KEYS

    if math.isnan(m["overshoot_pct"]):
        print(f"  angle metrics: no step (theta(0) = {theta0:g} rad at theta_d = {theta_d:g} rad);"
              " settling within the band of the largest error")  # fmt: skip
    else:
        print(f"  angle metrics: step of {theta_d - theta0:g} rad")
    for k in TABLE1_KEYS:
        print(f"  {k:<24} {m[k]:.6g}")


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweeps import StreamError, SweepSpec

    out = _output_file("--out", args.out)
    # Parquet rows are streamed to the file as they finish (bounded memory).
    stream = io.FRAMES.check(out, "--out").ext == ".parquet"
    try:
        spec = SweepSpec.load(args.config)
    except OSError as e:
        raise CliError(EXIT_USAGE, f"cannot read sweep config {args.config!r}: {_why(e)}") from e
    given = {"threads": args.threads, "chunk_size": args.chunk_size}
    spec = dataclasses.replace(spec, **{k: v for k, v in given.items() if v is not None})
    if spec.keep_trajectory and not stream:
        raise CliError(
            EXIT_USAGE,
            f"--out {str(out)!r}: keep_trajectory = true keeps arrays, which a CSV cell cannot "
            "hold; write to .parquet",
        )
    sc = spec.scenario
    client: Any = None  # a scheduler address, or the client of a local cluster
    cluster = None
    if args.scheduler:
        client = _connect(args.scheduler, args.connect_timeout)
    elif args.workers is not None:
        from dask.distributed import Client, LocalCluster

        try:
            cluster = LocalCluster(
                n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
        except (OSError, RuntimeError, TimeoutError) as e:
            raise CliError(EXIT_SCHEDULER, f"cannot start a local dask cluster: {e}") from e
    start = time.perf_counter()
    try:
        df = _quiet_sweep(spec, client=client, progress=not args.quiet, out=out if stream else None)
    except StreamError as e:
        raise CliError(EXIT_OUTPUT, str(e)) from e
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - start
    if not stream:
        _write_rows(df, out)
    print(f"{sc.name or 'scenario'}: {len(df)} samples in {elapsed:.1f} s, wrote {out}")
    counts = df["status"].value_counts()
    print("status: " + ", ".join(f"{k} {int(v)}" for k, v in counts.items()))
    ok = df[df["status"] == "ok"]
    if len(ok):
        import numpy as np

        from .sweeps.execute import metrics_of

        print(f"medians over {len(ok)} ok samples:")
        for k in metrics_of(spec.scenario):
            values = ok[k].to_numpy(dtype=float)
            missing = int(np.sum(~np.isfinite(values)))
            what = "never settled" if k.startswith("settling_time_s") else "without a value"
            note = f"  ({missing} {what}, left out)" if missing else ""
            print(f"  {k:<24} {ok[k].median():.6g}{note}")
    if df.attrs.get("interrupted"):
        raise CliError(
            EXIT_INTERRUPTED,
            f"interrupted: wrote the {len(df)} of {df.attrs['n_samples']} samples that finished "
            f"to {str(out)!r}",
        )
    return 0


def _write_rows(df: Any, out: Path) -> None:
    """Writes a sweep's rows to ``out``; if that fails for any reason, keeps
    them in Parquet beside the output (flexquant.sweeps.keep_rows) and says where."""
    from .sweeps import keep_rows

    try:
        io.FRAMES.write(df, out)
    except Exception as e:
        why = _why(e) if isinstance(e, OSError) else f"{type(e).__name__}: {e}"
        try:
            kept = (
                f"the {len(df)} rows were kept in {str(keep_rows(df, out))!r} "
                "(flexquant.sweeps.load_parquet)"
            )
        except Exception as e2:
            kept = f"the rows could not be kept either ({e2})"
        raise CliError(EXIT_OUTPUT, f"cannot write {str(out)!r}: {why}; {kept}") from e


def _cmd_plot(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .plotting import sweep_figures

    io.FRAMES.check(args.results, "results")
    folder = Path(args.out)
    if folder.exists() and not folder.is_dir():
        raise CliError(EXIT_USAGE, f"--out {args.out!r} is an existing file; give a folder")
    try:
        df = io.FRAMES.read(args.results, "results")
    except OSError as e:
        raise CliError(EXIT_USAGE, f"cannot read {args.results!r}: {_why(e)}") from e
    except Exception as e:
        raise CliError(
            EXIT_USAGE, f"{args.results!r} is not a sweep's results file: {type(e).__name__}: {e}"
        ) from e
    missing = [c for c in ("status", "settling_time_s", "tip_max_m") if c not in df.columns]
    if missing:
        raise CliError(
            EXIT_USAGE, f"{args.results!r} is not a sweep's results: no column {missing[0]!r}"
        )
    with _writing(folder):
        paths = sweep_figures(df, folder)
    for p in paths:
        print(f"wrote {p}")
    return 0


def _quiet_sweep(spec: SweepSpec, **kwargs: Any) -> pd.DataFrame:
    """The sweep, without its interruption warning: the command line says it
    in its own line after writing the results."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="sweep interrupted", category=RuntimeWarning)
        return spec.run(**kwargs)


def _connect(address: str, timeout: float) -> Client:
    """A dask client of the scheduler at ``address``, within ``timeout`` seconds."""
    from dask.distributed import Client

    try:
        return Client(address, timeout=timeout)
    except ValueError as e:
        raise CliError(EXIT_USAGE, f"--scheduler {address!r}: {e}") from e
    except (OSError, TimeoutError) as e:
        raise CliError(
            EXIT_SCHEDULER,
            f"cannot reach the dask scheduler at {address!r} within {timeout:g} s: {e}",
        ) from e


def _cmd_check_gains(args: argparse.Namespace) -> int:
    from .config import Scenario
    from .errors import invalid
    from .stability import check
    from .sweeps.spec import scenario_from

    sc = scenario_from(args.scenario, Path.cwd())
    if not isinstance(sc, Scenario):
        raise invalid(
            "scenario", repr(args.scenario), "the certificate (Theorem 1) is the single link's"
        )
    sigmas = None
    if args.sigmas:
        try:
            sigmas = [float(v) for v in args.sigmas.split(",")]
        except ValueError:
            raise invalid("sigmas", repr(args.sigmas), "7 comma-separated numbers > 0") from None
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


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error reported as the one line of every failure."""

    def error(self, message: str) -> NoReturn:
        command = self.prog.partition(" ")[2]  # "sweep" in "flexquant sweep"
        where = f"{command}: " if command else ""
        raise CliError(EXIT_USAGE, f"{where}{message} (see '{self.prog} --help')")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from .metrics import SETTLE_BAND, STEADY_WINDOW_S

    # --debug before or after the command; the command's default must not
    # override a --debug given before it.
    debug = _Parser(add_help=False)
    debug.add_argument(
        "--debug",
        action="store_true",
        default=argparse.SUPPRESS,
        help="on failure, also print the traceback",
    )
    p = _Parser(
        prog="flexquant",
        description=(
            "Simulate a flexible manipulator link under quantized, dead-zone boundary control "
            "(Zhao et al., IEEE TSMC 2023) and reproduce the paper's results."
        ),
        epilog="Run 'flexquant COMMAND --help' for the options of a command. Exit codes: "
        "0 success, 1 check-gains not certified, 2 usage or input error, 3 output not written, "
        "4 run failed, 5 dask scheduler unreachable, 70 internal error, 130 interrupted.",
    )
    p.add_argument("--debug", action="store_true", help="on failure, also print the traceback")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "reproduce",
        parents=[debug],
        help="run the paper's scenarios; write Table I, Figs. 3-11, Table II and Figs. 13-15",
        description="Runs the paper's Section IV scenarios (no control, proposed, PID, "
        "adaptive) and writes table1.csv, table1.md and fig3..fig11 PNGs into --out; then "
        "the model of its Section V rig, table2.csv, table2.md and fig13..fig15 PNGs.",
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

    tl = sub.add_parser(
        "two-link",
        parents=[debug],
        help="run the two-link arm's preset (beyond the paper); write its table and figures",
        description="Runs the two-link preset (De Luca and Siciliano's planar arm through "
        "quantized, dead-zoned actuators at both joints) for each method, or the arm of a "
        "scenario file, and writes "
        "two_link.csv, two_link.md, the joint angles, tip deflections and commands (PNG) and "
        "an animation of the arm (GIF) into --out.",
    )
    tl.add_argument("--out", default="out", help="output folder (default: out)")
    tl.add_argument("--t-end", type=float, default=None, help="horizon in s (default: 10)")
    tl.add_argument(
        "--methods",
        default=None,
        help="comma-separated laws of the preset, each at both joints "
        f"(default: {DEFAULT_METHODS})",
    )
    tl.add_argument(
        "--scenario",
        default=None,
        metavar="FILE",
        help="run the arm of this TOML file (TwoLinkScenario.save) instead of the preset",
    )
    tl.add_argument("--quiet", action="store_true", help="no progress bar")
    tl.set_defaults(func=_cmd_two_link)

    s = sub.add_parser(
        "simulate",
        parents=[debug],
        help="run one scenario from a TOML file or a preset",
        description="Runs the scenario in SCENARIO.toml (write one with "
        "flexquant.scenarios.paper('pid').save('pid.toml')) or a preset named FAMILY-METHOD "
        "(paper-pid, rig-proposed, ...) and prints its metrics.",
    )
    s.add_argument("scenario", help="scenario TOML file or a preset (paper-pid, rig-proposed, ...)")
    s.add_argument("--t-end", type=float, default=None, help="override the horizon [s]")
    s.add_argument(
        "--out",
        default=None,
        help="write the result to this file; the extension names the format: "
        f"{io.RESULTS.describe()}; .npz is added to a name without one",
    )
    s.add_argument(
        "--plot",
        default=None,
        help="write a hub angle / tip plot to this file (format from the suffix: .png, .pdf, ...)",
    )
    s.add_argument(
        "--animate",
        default=None,
        help="write an animation of the link to this file; the extension names the format: "
        f"{io.ANIMATIONS.describe()}",
    )
    s.set_defaults(func=_cmd_simulate)

    w = sub.add_parser(
        "sweep",
        parents=[debug],
        help="Monte Carlo / grid sweep of a scenario's parameters into a Parquet or CSV file",
        description="Runs the sweep described in CONFIG.toml: `scenario` (a preset such as "
        "'paper-proposed', a scenario TOML path or a [scenario] table), optional [overrides] "
        "(dotted path = value), `n`, `seed`, `method` ('random' or 'lhs') and a [space] table, "
        'e.g. "controller.kp" = ["uniform", 10, 30] (a distribution) or '
        '"controller.kd" = [2.0, 5.0, 8.0] (a grid axis). Prints status counts and medians.',
    )
    w.add_argument("config", help="sweep TOML file")
    w.add_argument(
        "--out",
        required=True,
        help=f"results file; the extension names the format: {io.FRAMES.describe()}",
    )
    w.add_argument(
        "--workers", type=_positive_int, default=None, help="run on a local dask cluster (>= 1)"
    )
    w.add_argument("--scheduler", default=None, help="dask scheduler address (host:port)")
    w.add_argument(
        "--connect-timeout",
        type=_positive_float,
        default=CONNECT_TIMEOUT_S,
        help="seconds to wait for --scheduler (default %(default)g)",
    )
    w.add_argument("--threads", type=_positive_int, default=None, help="threads per batch (>= 1)")
    w.add_argument(
        "--chunk-size",
        type=_positive_int,
        default=None,
        help="configs per batch (>= 1, default 64)",
    )
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_cmd_sweep)

    pl = sub.add_parser(
        "plot",
        parents=[debug],
        help="the standard plots of a saved sweep",
        description=f"Reads the results of 'flexquant sweep' ({' or '.join(io.FRAMES)}) and writes "
        "histograms.png, scatter_AXIS_METRIC.png for every axis, robustness_map.png (first two "
        "axes) and certified_map.png (a sweep with certify = true) into --out.",
    )
    pl.add_argument("results", help=f"sweep results file ({' or '.join(io.FRAMES)})")
    pl.add_argument("--out", default="plots", help="output folder (default: plots)")
    pl.set_defaults(func=_cmd_plot)

    c = sub.add_parser(
        "check-gains",
        parents=[debug],
        help="evaluate the stability conditions of Theorem 1 for a scenario's gains",
        description="Evaluates zeta_1..zeta_9, chi_1, gamma, epsilon and the ultimate bounds "
        "(29)-(30) for the proposed controller of SCENARIO (a TOML file, or a preset such as "
        "'paper-proposed'), "
        "searching sigma_1..sigma_7 unless --sigmas is given. Exits 0 when certified, 1 when not.",
    )
    c.add_argument(
        "scenario",
        help="scenario TOML file or a preset (paper-proposed, quanser-proposed, rig-proposed)",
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


def _fail(code: int, message: str, debug: bool) -> int:
    if debug:
        import traceback

        traceback.print_exc()
    print(f"flexquant: error: {' '.join(message.split())}", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    """Runs the command line; returns the exit code (see the module docstring)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    try:
        return _main(argv, debug)
    except KeyboardInterrupt:  # also one that arrives while an error is reported
        return _fail(EXIT_INTERRUPTED, "interrupted", debug)


def _main(argv: list[str], debug: bool) -> int:
    from .errors import FlexquantError

    try:
        args = build_parser().parse_args(argv)
        debug = bool(getattr(args, "debug", False))
        return int(args.func(args))
    except CliError as e:
        return _fail(e.code, str(e), debug)
    except KeyboardInterrupt:
        return _fail(EXIT_INTERRUPTED, "interrupted", debug)
    except FlexquantError as e:
        # parameter, file and refused-before-running errors are ValueErrors
        return _fail(EXIT_USAGE if isinstance(e, ValueError) else EXIT_RUN, str(e), debug)
    except OSError as e:
        where = f" {e.filename!r}" if e.filename else ""
        return _fail(EXIT_OUTPUT, f"i/o error{where}: {_why(e)}", debug)
    except Exception as e:
        return _fail(
            EXIT_INTERNAL,
            f"internal error: {type(e).__name__}: {e} (run with --debug for the traceback)",
            debug,
        )


if __name__ == "__main__":
    sys.exit(main())
