"""spool_dynamics: first-order lag τ ẋ_s = x_cmd − x_s between commanded and actual spool.

The score test differentiates the first-order expansion x_cmd − τ ẋ_cmd at τ = 0
(the lag's own derivative there); the full refit integrates x_s as a state,
starting from τ = 1 ms when the one-step estimate is not positive (a start near
τ = 0 would make the lag state stiff)."""

import dataclasses

from ...effect_search import Effect, EffectParameter


def _lag_as_state(model):
    return dataclasses.replace(model, spool_lag=True)


def make(rig):
    return Effect("spool_dynamics", "first-order spool lag tau dx_s/dt = x_cmd - x_s",
                  (EffectParameter("tau", "spool_time_constant", 0.0, 0.0, 0.5, 1e-3, "s",
                                   1e-3),), refit_variant=_lag_as_state)
