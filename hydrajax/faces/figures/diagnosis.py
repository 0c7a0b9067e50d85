"""Figures of ``hydrajax diagnose`` (matplotlib, Agg; PNG).

* :func:`time_series_figures` — ``overlay.png``: measured x_p, P_1, P_2 against
  the baseline and the augmented model (held-out segment shaded), and
  ``where.png``;
* :func:`bench_figures` — ``bench_diagnosis.png``: each bench curve measured,
  baseline (Chapter 4) and augmented, full range and around null, and
  ``where.png``;
* :func:`where_figure` — ``where.png``: share of residual energy against share
  of samples of each region the localisation reports.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...units import factor
from ._plot import pyplot

DPI = 110
#: Display unit of each bench curve: (factor from SI, unit).
BENCH_UNITS = {"leakage": (factor("m^3/s", "gallon/minute"), "GPM"),
               "flow_gain": (factor("m^3/s", "gallon/minute"), "GPM"),
               "pressure_gain": (factor("Pa", "psi"), "psi")}
#: Half-width of the zoom on null of the bench figure [A].
NULL_ZOOM = 2.5e-3


def _augmented_label(rep) -> str:
    return "augmented: " + (", ".join(rep["effects"]) or "none")


def time_series_figures(folder: Path, data, rep) -> None:
    """``overlay.png`` and ``where.png`` of a time-series diagnosis ``rep`` of ``data``."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    ch = rep["channel"]
    obs = data.observed
    base = np.asarray(ch.predict(rep["models"]["baseline"]))[:obs.shape[0]]
    fin = np.asarray(ch.predict(rep["models"]["final"]))[:obs.shape[0]]
    held = rep["heldout"][:, 0]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, (ax, nm, sc, u) in enumerate(zip(axes, ("x_p", "P_1", "P_2"), (1e3, 1e-5, 1e-5),
                                           ("mm", "bar", "bar"))):
        ax.plot(data.t, sc * obs[:, k], ".", ms=2, color="0.5", label="measured")
        ax.plot(data.t, sc * base[:, k], "-", lw=1, label="baseline")
        ax.plot(data.t, sc * fin[:, k], "--", lw=1, label=_augmented_label(rep))
        if np.any(held):
            ax.axvspan(data.t[held][0], data.t[-1], color="0.9", zorder=0)
        ax.set_ylabel(f"{nm} [{u}]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("measured vs baseline vs augmented (shaded: held-out segment)")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(folder / "overlay.png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    where_figure(folder, rep)


def where_figure(folder: Path, rep) -> None:
    """``where.png``: the regions of ``rep["where"]`` with a finite energy ratio."""
    w = [f for f in rep["where"] if np.isfinite(f.get("ratio", np.nan))]
    if not w:
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 0.5 + 0.5 * len(w)))
    y = np.arange(len(w))
    ax.barh(y - 0.2, [100 * f["energy_share"] for f in w], 0.4, label="residual energy")
    ax.barh(y + 0.2, [100 * f["sample_share"] for f in w], 0.4, label="samples")
    ax.set_yticks(y, [f"{f['channel']}: {f['region']}" for f in w], fontsize=7)
    ax.set_xlabel("share of the channel's residual energy, and of its samples [%]")
    ax.set_title("where the residual lies: regions holding more of the residual energy "
                 "than of the samples", fontsize=9)
    ax.legend(fontsize=8)
    ax.invert_yaxis()
    fig.tight_layout()
    fig.savefig(folder / "where.png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)


def bench_figures(folder: Path, curves: dict, rep) -> None:
    """``bench_diagnosis.png`` and ``where.png`` of a static diagnosis ``rep`` of
    ``curves`` (:class:`~hydrajax.workflows.fitting.bench.BenchCurveData` by name), one
    column per curve: the whole curve above, the zoom on null below."""
    plt = pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, len(curves), figsize=(5 * len(curves), 8), squeeze=False)
    for j, (name, c) in enumerate(curves.items()):
        f, u = BENCH_UNITS[c.kind]
        b = np.asarray(c.predict(rep["models"]["baseline"]))
        a = np.asarray(c.predict(rep["models"]["final"]))
        step = max(1, c.x.size // 4000)
        for ax, zoom in ((axes[0, j], None), (axes[1, j], NULL_ZOOM)):
            sel = np.abs(c.x) < zoom if zoom is not None else slice(None, None, step)
            ax.plot(1e3 * c.x[sel], f * c.y[sel], ".", ms=1, color="0.6", label="measured")
            ax.plot(1e3 * c.x[sel], f * b[sel], ".", ms=1, label="baseline (Ch. 4)")
            ax.plot(1e3 * c.x[sel], f * a[sel], ".", ms=1,
                    label="augmented: " + ", ".join(rep["effects"]))
            ax.set_xlabel("current [mA]")
            ax.set_ylabel(f"{name} [{u}]")
        axes[0, j].legend(fontsize=7, markerscale=8)
    fig.tight_layout()
    fig.savefig(folder / "bench_diagnosis.png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    where_figure(folder, rep)
