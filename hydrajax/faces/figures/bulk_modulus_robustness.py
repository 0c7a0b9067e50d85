"""Figures of the Chapter 5 robustness study (the ``ch5_robustness`` analysis):
trajectory and tracking error over the last period at the grid point nearest β_nom,
each controller (cf. thesis Figs. 5.3, 5.5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...workflows.bulk_modulus_robustness.analysis import DATASET_MODELS, trajectory_of
from ._plot import pyplot, save


def nominal_traces(ds) -> dict | None:
    """What :func:`trajectory_error_nominal` draws: at the grid point nearest β_nom,
    {"index", "beta_ratio", "phase" (t/T over the last period) [1], "reference" x_d [m],
    "errors" {controller: e = x_p − x_d [m]}}; None when ``ds`` holds no
    ``tracking_error`` and ``reference`` traces."""
    models = [(m, c) for m, c in DATASET_MODELS if f"tracking_error_{m}" in ds
              and f"reference_{m}" in ds]
    if not models:
        return None
    ratios = np.asarray(ds["beta_ratio"].values)
    i = int(np.argmin(np.abs(np.log(ratios))))
    sub = ds.isel(beta=i)
    return {"index": i, "beta_ratio": float(ratios[i]), "phase": sub["phase"].values,
            "reference": sub[f"reference_{models[0][0]}"].values,
            "errors": {c: sub[f"tracking_error_{m}"].values for m, c in models}}


def trajectory_error_nominal(ds, out_dir: Path) -> list[Path]:
    """Trajectory and tracking error over the last period at the grid point nearest
    β_nom (:func:`nominal_traces`), written as ``trajectory_error_nominal``; nothing
    without the traces."""
    traces = nominal_traces(ds)
    if traces is None:
        return []
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    phase, xd = traces["phase"], traces["reference"]
    ax1.plot(phase, xd, "k-", lw=2.5, alpha=0.35, label="x_d (reference)")
    for c, e in traces["errors"].items():
        ax1.plot(phase, xd + e, "--", label=f"x_p, {c}")
        ax2.plot(phase, e, label=c)
    ax1.set_ylabel("position [m]")
    ax2.set_ylabel("tracking error x_p − x_d [m]")
    ax2.set_xlabel("t/T over the last simulated period")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig_no = "5.3" if trajectory_of(ds) == "sine" else "5.5"
    ax1.set_title(f"Trajectory and tracking error at β/β_nom = {traces['beta_ratio']:.4g}\n"
                  f"(grid point nearest β_nom; cf. thesis Fig. {fig_no})", fontsize=9)
    return save(fig, plt, out_dir, "trajectory_error_nominal")
