"""Figure of an excitation design: the designed command and its predicted
response beside the built-in multisine and resonance excitations."""

from __future__ import annotations

from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._plot import pyplot, save


def design_figure(out: Path, design) -> None:
    """``design.png``: the designed command and its predicted x_p, P_1, P_2 against the
    built-in multisine and resonance excitations (nominal plant, adaptive solve)."""
    plt = pyplot()
    fig, axes = plt.subplots(4, 1, figsize=(7.0, 8.0), sharex=True)
    ts = design.ts
    styles = {"designed": ("C0", "-"), "multisine": ("C1", "--"), "resonance": ("C2", ":")}
    for k, (color, ls) in styles.items():
        a = design.assessments[k]
        label = f"{k} (criterion {a.criterion:.3g})"
        t, x = _sampled(a.signal, design.duration, 4 * ts.size)
        axes[0].plot(t, x * 1e3, color=color, ls=ls, lw=1, label=label)
        axes[1].plot(ts, a.states[:, 0] * 1e3, color=color, ls=ls, lw=1)
        axes[2].plot(ts, a.states[:, 2] * 1e-6, color=color, ls=ls, lw=1)
        axes[3].plot(ts, a.states[:, 3] * 1e-6, color=color, ls=ls, lw=1)
    b = design.bounds
    axes[0].axhline(b["spool"] * 1e3, color="k", lw=0.6)
    axes[0].axhline(-b["spool"] * 1e3, color="k", lw=0.6)
    for ax in axes[2:]:
        for key in ("pressure_low", "pressure_high"):
            ax.axhline(b[key] * 1e-6, color="k", lw=0.6)
    axes[0].set_ylabel("x_v [mm]")
    axes[1].set_ylabel("x_p [mm]")
    axes[2].set_ylabel("P_1 [MPa]")
    axes[3].set_ylabel("P_2 [MPa]")
    axes[3].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title(f"designed excitation for {', '.join(design.effects)} "
                      "(limits in black)", fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    save(fig, plt, out, "design")


def _sampled(signal, duration, n):
    t = np.linspace(0.0, duration, n)
    return t, np.asarray(eqx.filter_vmap(signal)(jnp.asarray(t)))
