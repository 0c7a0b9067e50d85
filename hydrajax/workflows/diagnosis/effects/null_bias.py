"""null_bias (static curves): the hydraulic null sits at input x_b instead of 0."""

from ...effect_search import Effect, EffectParameter


def make(rated_input):
    """``rated_input``: rated input (current [A]) of the valve."""
    return Effect("null_bias", "offset x_b of the hydraulic null",
                  (EffectParameter("x_b", "null_bias", 0.0, -0.5 * rated_input,
                                   0.5 * rated_input, 0.01 * rated_input, "A", 0.0),))
