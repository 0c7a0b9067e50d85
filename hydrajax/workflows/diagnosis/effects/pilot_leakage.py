"""pilot_leakage (static curves): a constant internal flow Q_p, independent of the input,
as from a first (pilot) stage; it adds to the blocked-port leakage Q_S only."""

from ...effect_search import Effect, EffectParameter


def make(scale):
    """``scale``: typical leakage flow of the data [m³/s]."""
    return Effect("pilot_leakage",
                  "constant internal flow Q_p added to the leakage curve (first stage)",
                  (EffectParameter("Q_p", "pilot_leakage", 0.0, None, None, scale, "m^3/s",
                                   0.1 * scale),))
