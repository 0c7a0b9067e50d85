"""spool_dynamics: first-order lag τ ẋ_s = x_cmd − x_s between commanded and actual spool.

The score test differentiates the first-order expansion x_cmd − τ ẋ_cmd at τ = 0
(the lag's own derivative there); the full refit integrates x_s as a state,
starting from τ = 1 ms when the one-step estimate is not positive (a start near
τ = 0 would make the lag state stiff), or from whichever of :data:`LAG_STARTS`
has a lower misfit."""

import dataclasses

from ...effect_search import Effect, EffectParameter


#: Further refit starts [s] (``EffectParameter.starts``), 1 ms to 0.1 s in steps of
#: about 3: on the designed leak/lag record (docs/design.md) a fit of a 5 ms lag
#: from 1 ms slides to τ → 0 with β lowered to 0.16 GPa (reduced χ² 362, 300 steps),
#: from 10 ms it converges to τ = 4.996 ms in 17 steps.
LAG_STARTS = (3e-3, 1e-2, 3e-2, 1e-1)


def _lag_as_state(model):
    return dataclasses.replace(model, spool_lag=True)


def make(rig):
    return Effect("spool_dynamics", "first-order spool lag tau dx_s/dt = x_cmd - x_s",
                  (EffectParameter("tau", "spool_time_constant", 0.0, 0.0, 0.5, 1e-3, "s",
                                   1e-3, starts=LAG_STARTS),), refit_variant=_lag_as_state)
