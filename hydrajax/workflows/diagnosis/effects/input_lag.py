"""input_lag (bench curves with a time base): a first-order lag τ_i of the input the valve
sees, τ_i ẋ_seen = x − x_seen (a slow pilot stage or current driver). On a sweep at rate
ẋ it shifts every curve by ẋ·τ_i along the sweep: the shift grows with the rate."""

from ...effect_search import Effect, EffectParameter


def make(sample_interval):
    """``sample_interval``: time between rows [s]."""
    return Effect("input_lag", "first-order lag tau_i of the input the valve sees",
                  (EffectParameter("tau_i", "input_lag", 0.0, 0.0, None, 10 * sample_interval,
                                   "s", 10 * sample_interval),))
