"""valve_lap: overlap (ε < 0, deadzone) or underlap (ε > 0, extra null gain) of every land, eq. (2.3)."""

from ...effect_search import Effect, EffectParameter


def make(rig):
    L = rig.L
    return Effect("valve_lap",
                  "lap ε of every land, u(±x_v, ε, L) (eq. 2.3): overlap ε < 0 is a deadzone, "
                  "underlap ε > 0 doubles the gain within |x_v| < ε",
                  (EffectParameter("lap", "lap", 0.0, -0.5 * L, 0.5 * L, 0.05 * L, "m",
                                   0.01 * L),))
