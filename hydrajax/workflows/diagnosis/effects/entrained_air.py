"""entrained_air: pressure-dependent bulk modulus, 1/β_eff = 1/β + X_air/max(P, P_floor)."""

from ...effect_search import Effect, EffectParameter


def make(rig):
    typ = 1e-3
    return Effect("entrained_air", "entrained air: 1/beta_eff = 1/beta + X_air/P",
                  (EffectParameter("X_air", "air_content", 0.0, 0.0, 0.2, typ, "1", 0.1 * typ),))
