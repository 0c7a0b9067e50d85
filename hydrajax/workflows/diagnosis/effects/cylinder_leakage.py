"""cylinder_leakage: cross-port leakage R_ip (P_1 − P_2) across the piston (eq. 5.1)."""

from ...effect_search import Effect, EffectParameter


def make(rig):
    # typical: a leak that passes 1 % of the valve's rated flow at P_L = P_S/2
    q_rated = rig.alpha * rig.L * (0.5 * (rig.PS - rig.PR)) ** 0.5
    typ = 0.01 * q_rated / (0.5 * (rig.PS - rig.PR))
    return Effect("cylinder_leakage", "cross-port leakage R_ip (P_1 - P_2) across the piston",
                  (EffectParameter("R_ip", "cylinder.leakage_coefficient", 0.0, 0.0, 1e4 * typ,
                                   typ, "m^3/(s Pa)", 0.1 * typ),))
