"""The paper reproduction: run the four Section IV scenarios, compare with
Table I, write Figs. 3-11; run the rig model of Section V, compare with
Table II, measure what each modelled effect of the rig does to each cell,
write the analogues of Figs. 13-15."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from . import scenarios
from .config import Scenario
from .errors import invalid
from .files import atomic_write
from .metrics import SETTLE_BAND, STEADY_WINDOW_S, TABLE1_KEYS
from .plotting import paper_figures, rig_figures
from .simulate import SimResult, simulate
from .twolink import TwoLinkScenario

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

#: Table II of the paper (experiment on the Quanser rig). None where the
#: paper prints "N/A".
PAPER_TABLE2: dict[str, dict[str, float | None]] = {
    "proposed": {
        "overshoot_pct": 0.20,
        "settling_time_s": 0.8505,
        "steady_state_error_rad": 0.0586,
        "tip_max_m": 0.0195,
        "tip_peak_to_peak_m": 0.0355,
        "tip_steady_m": 0.0011,
    },
    "pid": {
        "overshoot_pct": 3.12,
        "settling_time_s": 1.3403,
        "steady_state_error_rad": 0.1465,
        "tip_max_m": 0.0400,
        "tip_peak_to_peak_m": 0.0793,
        "tip_steady_m": 0.0031,
    },
    "adaptive": {
        "overshoot_pct": None,
        "settling_time_s": 1.0607,
        "steady_state_error_rad": 0.0586,
        "tip_max_m": 0.0240,
        "tip_peak_to_peak_m": 0.0557,
        "tip_steady_m": 0.0014,
    },
}

CONTROLLED = ("proposed", "pid", "adaptive")


def _without(sc: Scenario, effect: str) -> Scenario:
    """The rig scenario with one modelled effect switched off."""
    if effect == "saturation":
        return sc.replace(saturation=None)
    if effect == "back_emf":
        return sc.replace(drive=sc.drive.replace(km=0.0))
    if effect == "sensors":
        return sc.replace(sensors=None)
    if effect == "dead_zone":
        return sc.replace(dead_zone=None)
    if effect == "quantizer":
        return sc.replace(quantizer=None)
    raise invalid("effect", repr(effect), f"must be one of {', '.join(RIG_EFFECTS)}")


#: The rig model's effects whose share of each Table II cell is measured by
#: switching it off (:func:`rig_effects`).
RIG_EFFECTS = ("saturation", "back_emf", "sensors", "dead_zone", "quantizer")


def _run(
    family: str,
    methods: tuple[str, ...],
    t_end: float | None,
    progress: Callable[[str], None] | None,
    changes: dict[str, Any],
) -> dict[str, SimResult]:
    """Runs the presets of ``family`` for ``methods`` (optionally with a
    shorter horizon or other field changes); their results by method."""
    if t_end is not None:
        changes = {**changes, "t_end": t_end}
    results = {}
    for method in methods:
        sc = scenarios.preset(family, method)
        if changes:
            sc = sc.replace(**changes)
        if progress is not None:
            progress(method if family == "paper" else f"{family} {method}")
        results[method] = simulate(sc)
    return results


def run_paper(
    t_end: float | None = None, progress: Callable[[str], None] | None = None, **changes: Any
) -> dict[str, SimResult]:
    """Runs the four paper scenarios (optionally with a shorter horizon or other
    field changes) and returns their results by method."""
    return _run("paper", scenarios.METHODS, t_end, progress, changes)


#: The two readings of the paper's gains on the rig: the preset family of
#: each (``N m``: the laws give torques, carried to volts; ``V``: they give
#: volts). Table II is run under both.
GAIN_UNITS: dict[str, str] = {"N m": "rig", "V": "rig_volts"}


def run_rig(
    t_end: float | None = None,
    progress: Callable[[str], None] | None = None,
    gain_units: str = "N m",
    **changes: Any,
) -> dict[str, SimResult]:
    """Runs the rig model (``scenarios.rig``, or ``scenarios.rig_volts`` for
    ``gain_units="V"``) for the three controllers."""
    if gain_units not in GAIN_UNITS:
        raise invalid("gain_units", repr(gain_units), f"must be one of {', '.join(GAIN_UNITS)}")
    return _run(GAIN_UNITS[gain_units], CONTROLLED, t_end, progress, changes)


def rig_effects(results: dict[str, SimResult], **metric_args: Any) -> list[dict[str, Any]]:
    """For each controller, each effect of :data:`RIG_EFFECTS` and each Table
    II metric: the cell with the effect switched off, beside the full
    model's. A run that diverges without the effect has NaN cells and its
    reason in ``note``."""
    rows = []
    for method in CONTROLLED:
        full = results[method].metrics(**metric_args)
        for effect in RIG_EFFECTS:
            note = ""
            try:
                m = simulate(_without(results[method].scenario, effect)).metrics(**metric_args)
            except Exception as e:  # noqa: BLE001 - a diverging variant is a result
                m = {k: math.nan for k in TABLE1_KEYS}
                note = str(e).splitlines()[0]
            for key in TABLE1_KEYS:
                rows.append(
                    {
                        "method": method,
                        "effect": effect,
                        "metric": key,
                        "full": full[key],
                        "without": m[key],
                        "change": m[key] - full[key],
                        "note": note,
                    }
                )
    return rows


def rel_diff(ours: float, paper: float | None) -> float:
    if paper is None or paper == 0 or not math.isfinite(ours):
        return math.nan
    return (ours - paper) / abs(paper)


def table1_rows(
    results: dict[str, SimResult],
    table: dict[str, dict[str, float | None]] = PAPER_TABLE1,
    **metric_args: Any,
) -> list[dict[str, Any]]:
    """Our cell beside the paper's (``table``: Table I, or :data:`PAPER_TABLE2`)
    for each controller and metric."""
    rows = []
    for method in CONTROLLED:
        m = results[method].metrics(**metric_args)
        for key in TABLE1_KEYS:
            paper = table[method][key]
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


def write_table1(
    rows: list[dict[str, Any]],
    out: Path,
    settings: dict[str, Any],
    name: str = "table1",
    title: str = "# Table I: flexquant vs the paper",
) -> list[Path]:
    csv_path = out / f"{name}.csv"
    buf = io.StringIO(newline="")
    lead = ["gain_units"] if rows and "gain_units" in rows[0] else []
    w = csv.DictWriter(buf, fieldnames=[*lead, "method", "metric", "ours", "paper", "rel_diff"])
    w.writeheader()
    for r in rows:
        w.writerow({**r, "paper": "N/A" if r["paper"] is None else r["paper"]})
    with atomic_write(csv_path) as fh:
        fh.write(buf.getvalue().encode("utf-8"))
    md_path = out / f"{name}.md"
    lines = [
        title,
        "",
        "Settings: " + ", ".join(f"{k} = {v}" for k, v in settings.items()),
        "",
    ]
    for units in dict.fromkeys(r.get("gain_units") for r in rows):
        if units is not None:
            lines += [f"## Gains in {units}", ""]
        lines += [
            "| method | metric | ours | paper | relative difference |",
            "|---|---|---|---|---|",
        ]
        for r in rows:
            if r.get("gain_units") != units:
                continue
            rd = r["rel_diff"]
            rd_s = "" if math.isnan(rd) else f"{100 * rd:+.1f}%"
            lines.append(
                f"| {r['method']} | {r['metric']} | {_fmt(r['ours'])} | {_fmt(r['paper'])} "
                f"| {rd_s} |"
            )
        lines.append("")
    lines += [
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
    """Runs the reproduction and writes into ``out``: table1.csv/.md and
    Figs. 3-11 (the simulation study), table2.csv/.md, table2_effects.csv/.md
    and the analogues of Figs. 13-15 (the rig model). Returns the results,
    the table rows and the files written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise invalid("out", repr(str(out)), "is an existing file; the output is a folder")
    out.mkdir(parents=True, exist_ok=True)
    results = run_paper(t_end=t_end, progress=progress)
    metric_args = {"settle_band": settle_band, "steady_window_s": steady_window_s}
    rows = table1_rows(results, PAPER_TABLE1, **metric_args)
    settings = _settings(results, metric_args, ("n_nodes", "dt", "t_end", "quantizer", "dead_zone"))
    files = write_table1(rows, out, settings)
    if progress is not None:
        progress("figures")
    files += paper_figures(results, out)

    readings = {u: run_rig(t_end=t_end, progress=progress, gain_units=u) for u in GAIN_UNITS}
    rig = readings["N m"]
    rows2 = [
        {"gain_units": u, **r}
        for u, res in readings.items()
        for r in table1_rows(res, PAPER_TABLE2, **metric_args)
    ]
    settings2 = _settings(rig, metric_args, ("n_nodes", "dt", "ts", "t_end", "theta_d"))
    files += write_table1(
        rows2,
        out,
        settings2,
        "table2",
        "# Table II: the rig model vs the experiment, under both readings of the paper's gains\n\n"
        "`N m`: the laws give torques, carried to volts by 1 / 0.1284 (scenarios.rig); "
        "`V`: the laws give volts (scenarios.rig_volts).",
    )
    if progress is not None:
        progress("rig effects")
    effects = rig_effects(rig, **metric_args)
    files += _write_effects(effects, out)
    files += rig_figures(rig, out)
    return {
        "results": results,
        "rows": rows,
        "rig_results": rig,
        "rows2": rows2,
        "rig_volts_results": readings["V"],
        "effects": effects,
        "files": files,
    }


def _settings(
    results: dict[str, SimResult], metric_args: dict[str, Any], fields: tuple[str, ...]
) -> dict[str, Any]:
    """The metric settings and the proposed run's ``fields``, as a table's
    header states them."""
    sc = results["proposed"].scenario
    return {**metric_args, **{f: getattr(sc, f) for f in fields}}


def _write_effects(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    csv_path = out / "table2_effects.csv"
    buf = io.StringIO(newline="")
    fields = ["method", "effect", "metric", "full", "without", "change", "note"]
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    w.writerows(rows)
    with atomic_write(csv_path) as fh:
        fh.write(buf.getvalue().encode("utf-8"))
    md_path = out / "table2_effects.md"
    lines = [
        "# Table II cells of the rig model with each modelled effect switched off",
        "",
        "Each cell: the metric without the effect (the change from the full model).",
        "",
        "| method | effect | " + " | ".join(TABLE1_KEYS) + " |",
        "|---|---|" + "---|" * len(TABLE1_KEYS),
    ]
    by: dict[tuple[str, str], dict[str, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["method"], r["effect"]), {})[r["metric"]] = r
    for (method, effect), cells in by.items():
        text = [
            f"{_fmt(c['without'])} ({'' if c['change'] < 0 else '+'}{_fmt(c['change'])})"
            for c in (cells[k] for k in TABLE1_KEYS)
        ]
        note = next(iter(cells.values()))["note"]
        lines.append(
            f"| {method} | no {effect} | "
            + " | ".join(text)
            + (f" ({note})" if note else "")
            + " |"
        )
    with atomic_write(md_path) as fh:
        fh.write(("\n".join(lines) + "\n").encode("utf-8"))
    return [csv_path, md_path]


#: What the two-link report lists per method, with its unit.
TWO_LINK_COLUMNS: tuple[tuple[str, str], ...] = (
    ("error_1_deg", "deg"),
    ("error_2_deg", "deg"),
    ("tip_1_max_m", "m"),
    ("tip_2_max_m", "m"),
    ("tip_2_last_2s_m", "m"),
    ("tau_1_max_nm", "N m"),
    ("tau_2_max_nm", "N m"),
)


def two_link_rows(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Per method: each joint's final error to its target, each tip's
    largest deflection, link 2's largest tip deflection over the last 2 s
    (the ringing left), each joint's largest torque."""
    import numpy as np

    rows = []
    for method, res in results.items():
        late = res.t >= res.t[-1] - 2.0
        targets = [j.theta_d for j in res.scenario.joints]
        rows.append(
            {
                "method": method,
                "error_1_deg": math.degrees(float(res.series("theta_1")[-1]) - targets[0]),
                "error_2_deg": math.degrees(float(res.series("theta_2")[-1]) - targets[1]),
                "tip_1_max_m": float(np.max(np.abs(res.series("tip_1")))),
                "tip_2_max_m": float(np.max(np.abs(res.series("tip_2")))),
                "tip_2_last_2s_m": float(np.max(np.abs(res.series("tip_2")[late]))),
                "tau_1_max_nm": float(np.max(np.abs(res.series("tau_1")))),
                "tau_2_max_nm": float(np.max(np.abs(res.series("tau_2")))),
            }
        )
    return rows


def check_methods(methods: tuple[str, ...]) -> None:
    """Refuses an empty list or a name outside :data:`scenarios.METHODS`."""
    known = scenarios.METHODS
    if not methods:
        raise invalid("methods", "(none)", f"must name at least one of {', '.join(known)}")
    for m in methods:
        if m not in known:
            raise invalid("methods", repr(m), f"must be among {', '.join(known)}")


def two_link(
    out: str | Path,
    *,
    methods: tuple[str, ...] = ("proposed", "pid", "adaptive"),
    t_end: float | None = None,
    progress: Callable[[str], None] | None = None,
    arms: Mapping[str, TwoLinkScenario] | None = None,
) -> dict[str, Any]:
    """Runs the two-link preset (:func:`flexquant.scenarios.two_link`) for
    each method, or the arms of ``arms`` (label to scenario) instead, and
    writes into ``out``: two_link.csv and two_link.md (the columns of
    :data:`TWO_LINK_COLUMNS`, a row per run), the joint angles, tip
    deflections and commands, and the arm's animation; returns ``{"rows",
    "files", "results"}``."""
    from .plotting import two_link_figures

    if arms is None:
        check_methods(methods)
        arms = {m: scenarios.two_link(m) for m in methods}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for label, arm in arms.items():
        results[label] = arm.simulate(**({} if t_end is None else {"t_end": t_end}))
        if progress is not None:
            progress(label)
    rows = two_link_rows(results)
    csv_path, md_path = out / "two_link.csv", out / "two_link.md"
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=["method", *(k for k, _ in TWO_LINK_COLUMNS)])
    w.writeheader()
    w.writerows(rows)
    with atomic_write(csv_path) as fh:
        fh.write(buf.getvalue().encode("utf-8"))
    lines = [
        "# The two-link arm by run",
        "",
        "| run | " + " | ".join(f"{k} [{u}]" for k, u in TWO_LINK_COLUMNS) + " |",
        "|---|" + "---|" * len(TWO_LINK_COLUMNS),
    ]
    for r in rows:
        lines.append(
            f"| {r['method']} | " + " | ".join(_fmt(r[k]) for k, _ in TWO_LINK_COLUMNS) + " |"
        )
    with atomic_write(md_path) as fh:
        fh.write(("\n".join(lines) + "\n").encode("utf-8"))
    files = [csv_path, md_path, *two_link_figures(results, out)]
    if progress is not None:
        progress("figures")
    return {"rows": rows, "files": files, "results": results}
