"""Figures of the servovalve bench fit: measured and modelled curves (like thesis
Figs. 4.5–4.6) and the log-sensitivities of the curves to K, x_0, k."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import factor
from ._plot import pyplot, save

#: Plotted unit of each kind of bench curve.
CURVE_UNITS = {"leakage": "gallon/minute", "flow_gain": "gallon/minute",
               "pressure_gain": "psi"}
_SHOWN = {"gallon/minute": "GPM", "psi": "psi"}
_SI = {"leakage": "m^3/s", "flow_gain": "m^3/s", "pressure_gain": "Pa"}


def bench_fit_figures(folder: Path, bench) -> list[Path]:
    """``bench_curves`` and ``sensitivities`` (PNG and PDF) of a
    :class:`~hydrajax.workflows.fitting.servovalve_bench.BenchFit`."""
    return (bench_curves_figure(folder, bench.model_curves())
            + sensitivities_figure(folder, *bench.sensitivity_curves()))


def bench_curves_figure(folder: Path, curves: dict) -> list[Path]:
    """One panel per curve: measured points, least-squares and closed-form model."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 4))
    ma = factor("A", "mA")
    for ax, (name, c) in zip(np.atleast_1d(axes), curves.items()):
        unit = CURVE_UNITS[c["kind"]]
        f = factor(_SI[c["kind"]], unit)
        ax.plot(ma * c["x"], f * c["y"], ".", ms=1, color="0.6", label="measured")
        ax.plot(ma * c["x_sorted"], f * c["fitted"], "-", label="least squares")
        if c["closed_form"] is not None:
            ax.plot(ma * c["x_sorted"], f * c["closed_form"], "--",
                    label="closed form (4.13-4.16)")
        ax.set_xlabel("input current [mA]")
        ax.set_ylabel(f"{name} [{_SHOWN[unit]}]")
        ax.legend(fontsize=8)
    return save(fig, plt, folder, "bench_curves")


def sensitivities_figure(folder: Path, x, sensitivities: dict) -> list[Path]:
    """θ ∂Q_S/∂θ [m³/s] and θ ∂P_L/∂θ [Pa] against the current."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    ma = factor("A", "mA")
    for k in ("dQ_S/dlnK", "dQ_S/dlnx0", "dQ_S/dlnk"):
        a1.plot(ma * x, sensitivities[k], label=k.replace("dQ_S/dln", "θ ∂Q_S/∂"))
    for k in ("dP_L/dlnx0", "dP_L/dlnk"):
        a2.plot(ma * x, sensitivities[k], label=k.replace("dP_L/dln", "θ ∂P_L/∂"))
    a1.set_ylabel("θ ∂Q_S/∂θ [m³/s]")
    a2.set_ylabel("θ ∂P_L/∂θ [Pa]")
    a1.set_title("internal leakage Q_S: sensitivity to each parameter θ", fontsize=9)
    a2.set_title("blocked-port load pressure P_L: sensitivity to each parameter θ", fontsize=9)
    for a in (a1, a2):
        a.set_xlabel("input current [mA]")
        a.legend(fontsize=8)
    return save(fig, plt, folder, "sensitivities")
