"""Diagnosis of valve–cylinder–load time series (the ``hydrajax diagnose DATA.csv`` path)."""

from __future__ import annotations

import numpy as np

from ...kernel.solver import SolverSettings
from ..fitting import FitParameter, FitSettings
from .effects import system_effects
from .localise import localise_time_series
from .rig import RIG_PARAMETERS
from .timeseries import DEFAULT_SIGMA, time_series_channel
from .workflow import diagnose

#: Simulation settings of the fits (scaled atol: 1e-7 of S/2 and of P_S; tighter
#: settings changed the noise-normalised gaps by < 1e-4 on the test rig).
DEFAULT_SOLVER = SolverSettings("tsit5", 1e-5, 1e-7, 50_000)
DEFAULT_FIT = FitSettings(rtol=1e-6, atol=1e-8, max_steps=100, covariance="sigma")


def baseline_parameters(rig, plant):
    """The rig's calibration parameters as :class:`FitParameter` (within ×/÷ 10 of the rig value)."""
    out = []
    for name in rig.fit:
        path, unit = RIG_PARAMETERS[name]
        from ..fitting.parameters import ParameterSet

        v = float(ParameterSet.resolve(plant, [FitParameter(name, path)]).read(plant)[0])
        if v > 0:
            out.append(FitParameter(name, path, v / 10, v * 10, "linear", unit, v))
        else:  # e.g. no damping known: fit from a small positive value
            typ = {"load.b": 100.0 * rig.m, "load.k": 1e3}.get(name, 1.0)
            out.append(FitParameter(name, path, 0.0, 100 * typ, "linear", unit, typ))
    # the initial state is not known exactly (an unknown pressure offset in a
    # closed chamber integrates into a position drift): fit it too
    half = 0.5 * rig.stroke
    out.append(FitParameter("initial.x_p", "initial_position", -0.99 * half, 0.99 * half,
                            "linear", "m", 1e-5))
    for i, nm in enumerate(("P_1", "P_2")):
        out.append(FitParameter(f"initial.{nm}", f"initial_pressures[{i}]", rig.PR - 0.05 * (rig.PS - rig.PR),
                                rig.PS * 1.05, "linear", "Pa", 1e5))
    return out


def start_plant(rig, data, n_avg=8):
    """The baseline plant driven by the data's x_v, starting at the first rows' mean state."""
    n = min(n_avg, data.t.size)
    plant = rig.plant(data.command(), initial_position=float(np.mean(data.xp[:n])),
                      initial_pressures=(float(np.mean(data.P1[:n])), float(np.mean(data.P2[:n]))))
    from ..fitting.parameters import ParameterSet

    for p in baseline_parameters(rig, plant):
        if p.lower == 0.0:  # start strictly inside the bounds
            plant = ParameterSet.resolve(plant, [p]).insert(plant, np.asarray([0.01 * p.typical_value]))
    return plant


def diagnose_time_series(data, rig, *, effects=None, sigma=None, heldout_fraction=0.3,
                         solver: SolverSettings = DEFAULT_SOLVER,
                         fit_settings: FitSettings = DEFAULT_FIT, refit_top=2, max_effects=3,
                         log=None):
    """Find the missing effect(s) in ``data`` (a :class:`TimeSeries`) of ``rig``.

    Args:
        effects: candidate names (default: the whole system library).
        sigma: noise levels ``{"x_p": m, "P_1": Pa, "P_2": Pa}`` (default 1 µm, 20 kPa).
        heldout_fraction: the last part of the record used only to confirm a choice.

    Returns the report of :func:`hydrajax.workflows.diagnosis.workflow.diagnose`
    plus ``prediction`` callables for plotting."""
    sigma = dict(DEFAULT_SIGMA if sigma is None else sigma)
    plant = start_plant(rig, data)
    channel, held = time_series_channel(data, solver, sigma, heldout_fraction)
    n_train = int(np.sum(~held))
    cands = system_effects(rig, effects)

    def locate(model):
        return localise_time_series(data, np.asarray(channel.predict(model)), sigma, rig)

    rep = diagnose(plant, baseline_parameters(rig, plant), cands, [channel], [held],
                   fit_settings, n_train, refit_top=refit_top, max_effects=max_effects,
                   locate=locate, log=log)
    rep["channel"] = channel
    rep["heldout"] = held
    return rep
