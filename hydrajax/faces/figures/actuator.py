"""Figure of the actuator fit: measured output against the free simulations of the
baseline, the augmented model and the ARX reference over the whole record."""

from __future__ import annotations

from pathlib import Path

from ._plot import pyplot, save


def actuator_fit_figure(folder: Path, fit) -> list[Path]:
    """``actuator_fit`` (PNG and PDF) of an
    :class:`~hydrajax.workflows.actuator.ActuatorFit`: the simulations and their
    errors, the selection and test windows marked."""
    study, record = fit.study, fit.record
    n_fit, n_sel = study.settings.fit_samples, study.settings.selection_samples
    plt = pyplot()
    k = record.k
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    a1.plot(k, record.p, color="0.3", lw=1.2, label="measured")
    styles = {"arx": ("ARX", ":"), "baseline": ("baseline", "--"),
              "augmented": ("augmented (" + (", ".join(study.effects) or "none") + ")", "-")}
    for name, (label, ls) in styles.items():
        y = study.simulated[name]
        a1.plot(k, y, ls, lw=1, label=f"{label}, test rms {study.rms['test'][name]:.3f}")
        a2.plot(k, y - record.p, ls, lw=1, label=label)
    for ax in (a1, a2):
        ax.axvline(k[n_fit], color="k", lw=0.8)
        ax.axvline(k[n_sel], color="k", lw=0.5, ls=":")
    a1.set_ylabel("p [output unit]")
    a2.set_ylabel("simulated − measured")
    a2.set_xlabel("sample k")
    a1.legend(fontsize=8, loc="upper left")
    a1.set_title(f"free simulation from rest; fitted on k < {int(k[n_fit])} (solid line), "
                 "test after")
    return save(fig, plt, folder, "actuator_fit")
