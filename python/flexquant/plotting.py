"""Figures: a result's quick look and the paper's Figs. 3-11."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

METHOD_STYLE = {
    "proposed": {"color": "tab:red", "label": "proposed"},
    "pid": {"color": "tab:green", "label": "PID"},
    "adaptive": {"color": "tab:blue", "label": "adaptive [32]"},
    "none": {"color": "0.4", "label": "no control"},
}


def plot_result(result: Any, ax: Any = None) -> tuple[Any, Any, list[Any]]:
    """Hub angle and tip deflection against time. Returns (fig, axes, lines)."""
    import matplotlib.pyplot as plt

    if ax is None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    else:
        axes = np.atleast_1d(ax)
        fig = axes[0].figure
    lines = list(axes[0].plot(result.t, result.theta, label="theta"))
    if len(axes) > 1:
        lines += axes[1].plot(result.t, result.tip, label="alpha(L, t)")
        axes[1].set_ylabel("tip deflection [m]")
        axes[1].set_xlabel("t [s]")
    axes[0].set_ylabel("hub angle [rad]")
    for a in axes:
        a.grid(True, alpha=0.3)
    return fig, axes, lines


def _finish(fig: Any, ax: Any, path: Path, legend: bool = True, **labels: str) -> None:
    """Labels, grid and legend of a line plot, then save and close it."""
    import matplotlib.pyplot as plt

    ax.set(**labels)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _surface(path: Path, result: Any, field: np.ndarray, title: str, zlabel: str) -> None:
    import matplotlib.pyplot as plt

    t_step = max(1, len(result.t) // 800)
    z_step = max(1, len(result.z) // 64)
    t = result.t[::t_step]
    z = result.z[::z_step]
    Z, T = np.meshgrid(z, t)
    fig = plt.figure(figsize=(7, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(T, Z, field[::t_step, ::z_step], cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("z [m]")
    ax.set_zlabel(zlabel)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _lines(path: Path, results: Mapping[str, Any], key: str, ylabel: str, title: str,
           ref: float | None = None) -> None:  # fmt: skip
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for method, res in results.items():
        y = res.tip + res.z[-1] * res.theta if key == "kappa_L" else getattr(res, key)
        ax.plot(res.t, y, lw=1.2, **METHOD_STYLE.get(method, {"label": method}))
    if ref is not None:
        ax.axhline(ref, color="k", ls="--", lw=0.8, label="theta_d")
    _finish(fig, ax, path, xlabel="t [s]", ylabel=ylabel, title=title)


def paper_figures(results: Mapping[str, Any], out: str | Path) -> list[Path]:
    """Writes Figs. 3-11 as PNG files into ``out`` from the results of the
    four paper scenarios (keys "none", "proposed", "pid", "adaptive");
    returns the paths written."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []

    def p(name: str) -> Path:
        paths.append(out / name)
        return paths[-1]

    none, prop = results["none"], results["proposed"]
    _surface(p("fig3_alpha_no_control.png"), none, none.alpha,
             "Fig. 3: deflection alpha(z,t), no control", "alpha [m]")  # fmt: skip
    _surface(p("fig4_kappa_no_control.png"), none, none.kappa,
             "Fig. 4: displacement kappa(z,t), no control", "kappa [m]")  # fmt: skip
    _surface(p("fig5_alpha_proposed.png"), prop, prop.alpha,
             "Fig. 5: deflection alpha(z,t), proposed control", "alpha [m]")  # fmt: skip
    _surface(p("fig6_kappa_proposed.png"), prop, prop.kappa,
             "Fig. 6: displacement kappa(z,t), proposed control", "kappa [m]")  # fmt: skip
    controlled = {m: results[m] for m in ("proposed", "pid", "adaptive") if m in results}
    _lines(p("fig7_tip_deflection.png"), controlled, "tip", "alpha(L,t) [m]",
           "Fig. 7: end-point deflection")  # fmt: skip
    _lines(p("fig8_hub_angle.png"), controlled, "theta", "theta [rad]",
           "Fig. 8: angular position", ref=prop.scenario.theta_d)  # fmt: skip
    _lines(p("fig9_displacement_tip.png"), controlled, "kappa_L", "kappa(L,t) [m]",
           "Fig. 9: end-point displacement")  # fmt: skip

    # The proposed law chatters at the step rate, so instantaneous samples taken
    # every `stride` steps alias; the interval means are what the actuator delivers.
    interval = f"{1e3 * (prop.t[1] - prop.t[0]):g} ms" if len(prop.t) > 1 else "interval"
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(
        prop.t, prop.u_d_mean, lw=1.0, color="tab:orange", label=f"designed u_d ({interval} mean)"
    )
    ax.plot(
        prop.t, prop.v_mean, lw=1.0, color="tab:red", label=f"quantized Q(u_d) ({interval} mean)"
    )
    _finish(fig, ax, p("fig10_control_signals.png"), xlabel="t [s]", ylabel="control [N m]",
            title="Fig. 10: designed vs quantized control")  # fmt: skip

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(prop.t, prop.v, ".", ms=1.5, color="tab:red", alpha=0.5, label="samples (levels)")
    ax.plot(prop.t, prop.v_mean, lw=1.0, color="k", label=f"{interval} mean")
    _finish(fig, ax, p("fig11_quantized_signal.png"), xlabel="t [s]", ylabel="Q(u_d) [N m]",
            title="Fig. 11: quantized control signal")  # fmt: skip
    return paths
