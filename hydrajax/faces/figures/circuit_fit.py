"""Figure of a circuit fit: every measured channel against the fitted circuit's
prediction, and the residuals in units of the channel's noise level."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._plot import pyplot, save


def circuit_fit_figure(folder: Path, config, fitted) -> list[Path]:
    """``circuit_fit`` (PNG and PDF) of a
    :class:`~hydrajax.workflows.fitting.circuit_record.CircuitFit`."""
    plt = pyplot()
    channels = config.record.channels
    t = config.record.t
    fig, axes = plt.subplots(2, len(channels), figsize=(5.5 * len(channels), 6),
                             sharex=True, squeeze=False)
    for j, ch in enumerate(channels):
        top, bottom = axes[0, j], axes[1, j]
        top.plot(t, ch.observed, ".", ms=3, color="0.4", label=f"measured ({ch.column})")
        top.plot(t, fitted.predicted[ch.output], "-", lw=1.2,
                 label=f"fitted, rms {fitted.result.channel_rms[ch.output]:.3g} {ch.unit}")
        top.set_ylabel(f"{ch.output} [{ch.unit}]")
        top.legend(fontsize=8)
        bottom.plot(t, (fitted.predicted[ch.output] - ch.observed) / ch.sigma, ".", ms=3)
        bottom.axhline(0.0, color="k", lw=0.6)
        bottom.set_ylabel("(fitted − measured)/σ")
        bottom.set_xlabel("t [s]")
        spread = float(np.std((fitted.predicted[ch.output] - ch.observed) / ch.sigma))
        bottom.set_ylim(-5 * max(1.0, spread), 5 * max(1.0, spread))
    names = ", ".join(p.path for p in fitted.parameters)
    fig.suptitle(f"{config.circuit_file.name}: fitted {names}", fontsize=9)
    return save(fig, plt, folder, "circuit_fit")
