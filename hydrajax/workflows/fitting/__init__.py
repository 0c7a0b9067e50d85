"""Differentiable least-squares fitting of any model parameters to any data (optimistix).

See ``docs/fitting.md``. The pieces:

* :class:`FitParameter` — which leaf (by path), bounds, log/linear scaling;
* :class:`Channel` — measured data, its prediction and noise level
  (static servovalve curves, time series through the kernel, or any function);
* :func:`fit`, :func:`fit_many` — the solve (jit, vmap over starts or datasets),
  returning a :class:`FitResult` with covariance and identifiability;
* :mod:`.servovalve_bench` — the Chapter 4 leakage model fitted to the static
  bench curves: configuration, fit, and the model file ``hydrajax.fitted_valve.v1``.
"""

from .channels import (
    AbstractCurveTerm as AbstractCurveTerm,
    Channel as Channel,
    SimulatedOutput as SimulatedOutput,
    ValveTestModel as ValveTestModel,
    control_flow_channel as control_flow_channel,
    leakage_channel as leakage_channel,
    load_pressure_channel as load_pressure_channel,
    predict_control_flow as predict_control_flow,
    predict_internal_leakage as predict_internal_leakage,
    predict_load_pressure as predict_load_pressure,
    stack_channels as stack_channels,
    time_series_channel as time_series_channel,
)
from .parameters import FitParameter as FitParameter, ParameterSet as ParameterSet
from .solve import (
    FitResult as FitResult,
    FitSettings as FitSettings,
    UNIDENTIFIABLE_SHARE as UNIDENTIFIABLE_SHARE,
    best_fit as best_fit,
    fit as fit,
    fit_many as fit_many,
    replace_channel_data as replace_channel_data,
)
