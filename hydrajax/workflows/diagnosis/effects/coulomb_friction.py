"""coulomb_friction: μ tanh(ẋ_p/v_s), a smoothed Coulomb friction (v_s from the rig)."""

from ...effect_search import Effect, EffectParameter


def make(rig):
    typ = 0.01 * (rig.PS - rig.PR) * rig.A1  # 1 % of the stall force
    return Effect("coulomb_friction", "Coulomb friction mu tanh(v/v_s) on the piston",
                  (EffectParameter("mu", "cylinder.coulomb_friction", 0.0, 0.0, 100 * typ, typ,
                                   "N", 0.1 * typ),))
