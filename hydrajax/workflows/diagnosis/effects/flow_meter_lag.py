"""flow_meter_lag (bench curves with a time base): a first-order lag τ_Q of the flow
readings (leakage and flow-gain curves), τ_Q ẏ = Q − y: a sluggish flow meter. It
flattens and delays a peak the faster the sweep crosses it."""

from ...effect_search import Effect, EffectParameter


def make(sample_interval):
    """``sample_interval``: time between rows [s]."""
    return Effect("flow_meter_lag", "first-order lag tau_Q of the flow readings",
                  (EffectParameter("tau_Q", "flow_meter_lag", 0.0, 0.0, None,
                                   10 * sample_interval, "s", 10 * sample_interval),))
