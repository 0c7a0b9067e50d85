"""Figures of the Chapter 3 accuracy study (matplotlib, Agg; PNG and PDF).

* :func:`typical_response` — Q_L,non and Q_L,sim over the last period at one
  frequency for the reference set, both valve types (thesis Figs. 3.3, 3.5);
* :func:`errors_vs_frequency` — e_∞ and e_2 against f/f_h for every parameter
  set, one figure per valve type (thesis Figs. 3.4, 3.6);
* :func:`flow_vs_spool` — Q_L against x_v from eq. (2.12) for an overlapped and
  an underlapped valve at several load pressures (thesis Figs. 2.8, 2.9);
* :func:`chart_contours` — e_∞ over (f/f_h, ζ_h) for each lap ratio with the
  bound drawn, and the frequency limit over (ζ_h, ε/L).

:func:`accuracy_figures` and :func:`chart_contours` are the figures of the
``ch3_accuracy`` and ``ch3_chart`` analyses.
"""

from __future__ import annotations

from pathlib import Path

import jax.numpy as jnp
import numpy as np

from ...components import PiecewiseLinearValve, Supply
from ...workflows.valve_accuracy import AccuracyChart
from ._plot import pyplot, save

#: The frequency of the typical-response figure [Hz] (thesis Figs. 3.3, 3.5).
TYPICAL_FREQUENCY = 75.0


def accuracy_figures(ds, out_dir: Path) -> list[Path]:
    """The figures of the ``ch3_accuracy`` analysis: the typical response at 75 Hz on
    the reference set (the first ``set``), the errors against frequency and the flow
    against spool position."""
    fh = float(ds["natural_frequency"].isel(lap=0, f_over_fh=0).sel(set=str(ds["set"].values[0])))
    paths = typical_response(ds, out_dir, f_over_fh=TYPICAL_FREQUENCY / fh,
                             stem="fig3_3_3_5_typical_response_75Hz")
    paths += errors_vs_frequency(ds, out_dir, stem="fig3_4_3_6_errors")
    paths += flow_vs_spool(out_dir, stem="fig2_8_2_9_flow_vs_spool")
    return paths


def typical_response(ds, out_dir: Path, *, f_over_fh: float, set_label: str | None = None,
                     stem: str = "typical_response", title_frequency: str = "") -> list[Path]:
    plt = pyplot()
    set_label = set_label if set_label is not None else str(ds["set"].values[0])
    sub = ds.sel(set=set_label).sel(f_over_fh=f_over_fh, method="nearest")
    laps = [str(v) for v in ds["lap"].values]
    fig, axes = plt.subplots(1, len(laps), figsize=(5.2 * len(laps), 3.9), squeeze=False)
    phase = sub["phase"].values
    for ax, lap in zip(axes[0], laps):
        s = sub.sel(lap=lap)
        for name, style, label in (("Q_L_nonlinear", "-", "Q_L,non (3.2)+(3.4)"),
                                   ("Q_L_nonlinear_cv", ":", "Q_L,non, constant volumes (3.6)"),
                                   ("Q_L_simplified", "--", "Q_L,sim (3.3)")):
            if name in s:
                ax.plot(phase, 1e3 * s[name].values, style, label=label)
        e = float(s["e_inf"]) if "e_inf" in s else float("nan")
        ax.set_title(f"{lap}: e_∞ = {e:.3f}", fontsize=9)
        ax.set_xlabel("t/T over the last period")
        ax.set_ylabel("Q_L [L/s]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fh = float(sub["natural_frequency"].values.ravel()[0]) if "natural_frequency" in sub else float("nan")
    ratio = float(sub["f_over_fh"])
    fig.suptitle(f"Typical response, set {set_label}: f/f_h = {ratio:.3f} (f = {ratio * fh:.1f} Hz"
                 f"{title_frequency}) (cf. thesis Figs. 3.3, 3.5)", fontsize=9)
    return save(fig, plt, out_dir, stem)


def errors_vs_frequency(ds, out_dir: Path, *, bound: float = 0.10, stem: str = "errors_vs_frequency") -> list[Path]:
    plt = pyplot()
    paths = []
    x = np.asarray(ds["f_over_fh"].values, float)
    markers = ["o", "s", "^", "v", "D", "x"]
    for lap in [str(v) for v in ds["lap"].values]:
        fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0), sharey=True)
        for ax, (ei, e2, label) in zip(axes, (("e_inf", "e_2", "variable volumes (3.4)"),
                                              ("e_inf_cv", "e_2_cv", "constant volumes (3.6)"))):
            for k, s in enumerate(ds["set"].values):
                sub = ds.sel(set=s, lap=lap)
                mk = markers[k % len(markers)]
                ax.plot(x, sub[ei].values, "-" + mk, ms=3, lw=1, label=f"e_∞, set {s}")
                ax.plot(x, sub[e2].values, ":" + mk, ms=3, lw=1, label=f"e_2, set {s}")
            ax.axhline(bound, color="k", lw=0.8, ls="--")
            ax.axvline(1 / 3, color="grey", lw=0.8, ls="--")
            ax.set_xscale("log")
            ax.set_xlabel("f/f_h")
            ax.set_title(f"{lap} valve, {label}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
        axes[0].set_ylabel("relative error of Q_L")
        axes[1].legend(fontsize=6, ncol=2)
        fig.suptitle("Errors of the simplified valve model (3.3) over the Table 3.1 sets "
                     f"(cf. thesis Fig. {'3.4' if lap.startswith('under') else '3.6'}); missing points: "
                     "piston left the stroke", fontsize=9)
        paths += save(fig, plt, out_dir, f"{stem}_{lap}")
    return paths


def flow_vs_spool(out_dir: Path, *, flow_coefficient=10e-6, spool_stroke=10e-3, lap_ratio=0.1,
                  supply_pressure=1.6e7, return_pressure=3.7e5, stem="flow_vs_spool") -> list[Path]:
    """Q_L(x_v) of eq. (2.12) at P_L/(P_S − P_R) = −0.5, 0, 0.5 (thesis Figs. 2.8, 2.9)."""
    plt = pyplot()
    supply = Supply(supply_pressure, return_pressure)
    dp = supply_pressure - return_pressure
    x = np.linspace(-1.2 * spool_stroke, 1.2 * spool_stroke, 961)
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4.0), sharey=True)
    for ax, sign, name in ((axes[0], -1, "overlapped (cf. Fig. 2.8)"), (axes[1], +1, "underlapped (cf. Fig. 2.9)")):
        lap = sign * lap_ratio * spool_stroke
        valve = PiecewiseLinearValve(flow_coefficient, spool_stroke, lap, lap)
        for r in (-0.5, 0.0, 0.5):
            q = np.asarray(valve.load_flow(jnp.asarray(x), r * dp, supply))
            ax.plot(1e3 * x, 1e3 * q, label=f"P_L = {r:+.1f}(P_S − P_R)")
        ax.axvline(1e3 * abs(lap), color="grey", lw=0.6, ls=":")
        ax.axvline(-1e3 * abs(lap), color="grey", lw=0.6, ls=":")
        ax.set_title(f"{name}: ε = {1e3 * lap:+.1f} mm, L = {1e3 * spool_stroke:g} mm", fontsize=9)
        ax.set_xlabel("x_v [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("Q_1 = Q_2 = Q_L [L/s]")
    fig.suptitle("Simplified valve flow against spool position, eq. (2.12)", fontsize=9)
    return save(fig, plt, out_dir, stem)


def chart_contours(ds, out_dir: Path, *, bound: float = 0.10, stem: str = "accuracy_chart") -> list[Path]:
    plt = pyplot()
    chart = AccuracyChart.from_dataset(ds)
    n = len(chart.lap_ratio)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.0 * rows), squeeze=False, sharex=True,
                             sharey=True)
    levels = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5]
    lf = np.log10(chart.f_over_fh)
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.axis("off")
            continue
        e = chart.e_inf[:, k, :]
        cs = ax.contourf(lf, chart.zeta, np.log10(np.clip(e, 1e-4, None)), levels=20, cmap="viridis")
        c = ax.contour(lf, chart.zeta, e, levels=levels, colors="w", linewidths=0.5)
        ax.clabel(c, fontsize=6, fmt=lambda v: f"{100 * v:g}%")
        ax.contour(lf, chart.zeta, e, levels=[bound], colors="r", linewidths=1.6)
        ax.set_title(f"ε/L = {chart.lap_ratio[k]:+.2f}", fontsize=9)
        if k % cols == 0:
            ax.set_ylabel("ζ_h")
        if k // cols == rows - 1:
            ax.set_xlabel("log10(f/f_h)")
    fig.colorbar(cs, ax=axes.ravel().tolist(), label="log₁₀ e_∞")
    fig.suptitle(f"e_∞ of the simplified valve model; red: e_∞ = {100 * bound:g} %", fontsize=9)
    paths = save(fig, plt, out_dir, stem, tight=False)
    # The frequency limit over (ζ_h, ε/L).
    lim = np.array([[chart.limit(z, lr, bound)["f_over_fh"] for lr in chart.lap_ratio] for z in chart.zeta])
    fig, ax = plt.subplots(figsize=(5.6, 4.2))
    cs = ax.contourf(chart.lap_ratio, chart.zeta, lim, levels=12, cmap="magma")
    c = ax.contour(chart.lap_ratio, chart.zeta, lim, levels=[0.1, 0.2, 1 / 3, 0.5], colors="w", linewidths=0.7)
    ax.clabel(c, fontsize=7, fmt=lambda v: f"{v:.2f}")
    fig.colorbar(cs, label=f"largest f/f_h with e_inf <= {100 * bound:g} %")
    ax.set_xlabel("lap ratio ε/L (< 0 overlapped, > 0 underlapped)")
    ax.set_ylabel("ζ_h")
    ax.set_title("A-priori accuracy chart (constant chamber volumes, eq. 3.6)", fontsize=9)
    return paths + save(fig, plt, out_dir, stem + "_limit")
