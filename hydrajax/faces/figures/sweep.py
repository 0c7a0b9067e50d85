"""The figures of a sweep configuration: those it asks for in ``[[outputs.figures]]``
(metrics against an axis, stored traces) and those of its ``[summary] analyses``
(:data:`ANALYSIS_FIGURES`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...units import unit_suffix
from ..config import axis_value
from . import bulk_modulus_robustness, valve_accuracy
from ._plot import pyplot, save

#: The figures of the sweep analyses (by registered name; an analysis without an entry
#: draws none): (dataset, folder) -> the files written.
ANALYSIS_FIGURES: dict[str, Callable[[object, Path], list[Path]]] = {
    "ch3_accuracy": valve_accuracy.accuracy_figures,
    "ch3_chart": valve_accuracy.chart_contours,
    "ch5_robustness": bulk_modulus_robustness.trajectory_error_nominal,
}


def _symbol(ds, name: str) -> str:
    """How a person writes the variable: its ``long_name`` (``f/f_h``), else its name."""
    return ds[name].attrs.get("long_name", name)


def _label(ds, name: str) -> str:
    """Axis label: the symbol, with the unit in brackets unless dimensionless."""
    unit = ds[name].attrs.get("units", "")
    return _symbol(ds, name) + (f" [{unit}]" if unit_suffix(unit) else "")


def _selected(ds, select: dict):
    """The dataset at the entry nearest to ``select`` on each axis (label or SI value)."""
    sub = ds
    for dim, value in select.items():
        if sub[dim].dtype.kind == "U":
            sub = sub.sel({dim: value})
        else:
            sub = sub.sel({dim: value}, method="nearest")
    return sub


def metrics_figure(ds, fig_cfg, out_dir: Path, select: dict | None = None) -> list[Path]:
    """Metrics against ``x``, one line per entry of ``lines`` (and per metric), at
    the ``select``-ed entries of other axes."""
    ds = _selected(ds, select or {})
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    styles = ["-o", "--s", ":^", "-.v"]
    entries = [None] if fig_cfg.lines is None else list(ds[fig_cfg.lines].values)
    for mi, metric in enumerate(fig_cfg.metrics):
        for entry in entries:
            sub = ds if entry is None else ds.sel({fig_cfg.lines: entry})
            x = np.asarray(sub[fig_cfg.x].values, float).ravel()
            y = np.asarray(sub[metric].values, float).ravel()
            order = np.argsort(x)
            label = _symbol(ds, metric) + ("" if entry is None else f", {entry}")
            ax.plot(x[order], y[order], styles[mi % len(styles)], label=label)
    ax.set_xlabel(_label(ds, fig_cfg.x))
    symbols = ", ".join(_symbol(ds, m) for m in fig_cfg.metrics)
    units = {ds[m].attrs.get("units", "") for m in fig_cfg.metrics}
    unit = units.pop() if len(units) == 1 else ""
    ax.set_ylabel(symbols + (f" [{unit}]" if unit_suffix(unit) else ""))
    if fig_cfg.logx:
        ax.set_xscale("log")
    if fig_cfg.logy:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(fig_cfg.title or symbols, fontsize=9)
    return save(fig, plt, out_dir, fig_cfg.file)


def trace_figure(ds, fig_cfg, out_dir: Path, select: dict, models: list[str]) -> list[Path]:
    """The stored last-period trace of every model for the selected scenario."""
    plt = pyplot()
    sub = _selected(ds, select)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for m in models:
        name = f"{fig_cfg.output}_{m}"
        ax.plot(sub["phase"].values, sub[name].values, label=m)
    unit = ds[f"{fig_cfg.output}_{models[0]}"].attrs.get("units", "")
    ax.set_xlabel("t/T over the last period")
    ax.set_ylabel(f"{fig_cfg.output} [{unit}]")
    chosen = ", ".join(f"{d} = {_fmt(sub[d].values, sub[d].attrs.get('units', ''))}" for d in select)
    ax.set_title((fig_cfg.title or fig_cfg.output) + (f"\n(scenario: {chosen})" if chosen else ""),
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return save(fig, plt, out_dir, fig_cfg.file)


def _fmt(value, unit) -> str:
    value = np.asarray(value)
    if value.dtype.kind == "U":
        return str(value)
    return f"{float(value):.4g}{unit_suffix(unit)}"


def make_figures(ds, loaded, out_dir: Path) -> list[Path]:
    """All figures of a configuration, written to ``out_dir``: its ``[[outputs.figures]]``,
    then those of its analyses."""
    spec = loaded.spec
    paths = []
    for fig_cfg in loaded.config.outputs.figures:
        select = {k: axis_value(spec, k, v) for k, v in fig_cfg.select.items()}
        if fig_cfg.kind == "metrics":
            paths += metrics_figure(ds, fig_cfg, out_dir, select)
        else:
            paths += trace_figure(ds, fig_cfg, out_dir, select, [m.name for m in spec.models])
    for name in spec.analyses:
        if name in ANALYSIS_FIGURES:
            paths += ANALYSIS_FIGURES[name](ds, out_dir)
    return paths
