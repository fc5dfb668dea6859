"""The paper reproduction: run the four Section IV scenarios, compare with
Table I, write the figures."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import scenarios
from .errors import invalid
from .files import atomic_write
from .metrics import SETTLE_BAND, STEADY_WINDOW_S, TABLE1_KEYS
from .plotting import paper_figures
from .simulate import SimResult, simulate

#: Table I of the paper (simulation). None where the paper prints "N/A".
PAPER_TABLE1: dict[str, dict[str, float | None]] = {
    "proposed": {
        "overshoot_pct": 3.78,
        "settling_time_s": 0.6890,
        "steady_state_error_rad": 0.0004,
        "tip_max_m": 0.0878,
        "tip_peak_to_peak_m": 0.1691,
        "tip_steady_m": 0.0019,
    },
    "pid": {
        "overshoot_pct": None,
        "settling_time_s": 1.3093,
        "steady_state_error_rad": 0.0018,
        "tip_max_m": 0.0878,
        "tip_peak_to_peak_m": 0.1622,
        "tip_steady_m": 0.0034,
    },
    "adaptive": {
        "overshoot_pct": None,
        "settling_time_s": 1.5533,
        "steady_state_error_rad": 0.0010,
        "tip_max_m": 0.0878,
        "tip_peak_to_peak_m": 0.1590,
        "tip_steady_m": 0.0028,
    },
}

CONTROLLED = ("proposed", "pid", "adaptive")


def run_paper(
    t_end: float | None = None, progress: Callable[[str], None] | None = None, **changes: Any
) -> dict[str, SimResult]:
    """Runs the four paper scenarios (optionally with a shorter horizon or other
    field changes) and returns their results by method."""
    results = {}
    for method in scenarios.METHODS:
        sc = scenarios.paper(method)
        if t_end is not None:
            changes = {**changes, "t_end": t_end}
        if changes:
            sc = sc.replace(**changes)
        if progress is not None:
            progress(method)
        results[method] = simulate(sc)
    return results


def rel_diff(ours: float, paper: float | None) -> float:
    if paper is None or paper == 0 or not math.isfinite(ours):
        return math.nan
    return (ours - paper) / abs(paper)


def table1_rows(results: dict[str, SimResult], **metric_args: Any) -> list[dict[str, Any]]:
    rows = []
    for method in CONTROLLED:
        m = results[method].metrics(**metric_args)
        for key in TABLE1_KEYS:
            paper = PAPER_TABLE1[method][key]
            rows.append(
                {
                    "method": method,
                    "metric": key,
                    "ours": m[key],
                    "paper": paper,
                    "rel_diff": rel_diff(m[key], paper),
                }
            )
    return rows


def _fmt(x: float | None) -> str:
    if x is None:
        return "N/A"
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    return f"{x:.4g}"


def write_table1(rows: list[dict[str, Any]], out: Path, settings: dict[str, Any]) -> list[Path]:
    csv_path = out / "table1.csv"
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=["method", "metric", "ours", "paper", "rel_diff"])
    w.writeheader()
    for r in rows:
        w.writerow({**r, "paper": "N/A" if r["paper"] is None else r["paper"]})
    with atomic_write(csv_path) as fh:
        fh.write(buf.getvalue().encode("utf-8"))
    md_path = out / "table1.md"
    lines = [
        "# Table I: flexquant vs the paper",
        "",
        "Settings: " + ", ".join(f"{k} = {v}" for k, v in settings.items()),
        "",
        "| method | metric | ours | paper | relative difference |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        rd = r["rel_diff"]
        rd_s = "" if math.isnan(rd) else f"{100 * rd:+.1f}%"
        lines.append(
            f"| {r['method']} | {r['metric']} | {_fmt(r['ours'])} | {_fmt(r['paper'])} | {rd_s} |"
        )
    lines += [
        "",
        "`nan` settling time: not within the band by the end of the run. "
        "Paper N/A overshoot: the paper reports no overshoot.",
    ]
    with atomic_write(md_path) as fh:
        fh.write(("\n".join(lines) + "\n").encode("utf-8"))
    return [csv_path, md_path]


def reproduce(
    out: str | Path,
    t_end: float | None = None,
    progress: Callable[[str], None] | None = None,
    settle_band: float = SETTLE_BAND,
    steady_window_s: float = STEADY_WINDOW_S,
) -> dict[str, Any]:
    """Runs the reproduction and writes table1.csv, table1.md and Figs. 3-11
    into ``out``. Returns the results, the table rows and the files written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise invalid("out", repr(str(out)), "is an existing file; the output is a folder")
    out.mkdir(parents=True, exist_ok=True)
    results = run_paper(t_end=t_end, progress=progress)
    metric_args = {"settle_band": settle_band, "steady_window_s": steady_window_s}
    rows = table1_rows(results, **metric_args)
    sc = results["proposed"].scenario
    settings = {
        **metric_args,
        "n_nodes": sc.n_nodes,
        "dt": sc.dt,
        "t_end": sc.t_end,
        "quantizer": sc.quantizer,
        "dead_zone": sc.dead_zone,
    }
    files = write_table1(rows, out, settings)
    if progress is not None:
        progress("figures")
    files += paper_figures(results, out)
    return {"results": results, "rows": rows, "files": files}
