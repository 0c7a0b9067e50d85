"""valve_leakage: the Chapter 4 leakage model around null (eqs. 4.4–4.5).

Every land gains the opening x_0²/(x_0 + k·max(−z, 0)); the leakage gain k is
fitted with x_0 (its start is the rig's ``leakage_gain``)."""

from ...effect_search import Effect, EffectParameter


def make(rig):
    L = rig.L
    return Effect("valve_leakage",
                  "Chapter 4 land leakage x_0²/(x_0 + k|z|) around null (eqs. 4.4-4.5)",
                  (EffectParameter("x0", "null_opening", 0.0, 0.0, 0.5 * L, 0.02 * L, "m",
                                   0.01 * L),
                   EffectParameter("k", "leakage_gain", rig.leakage_gain, 1e-3, 100.0, 1.0, "1",
                                   rig.leakage_gain, score=False)))
