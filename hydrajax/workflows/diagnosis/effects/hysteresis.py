"""hysteresis (static curves): a null offset ±h that follows the sweep direction.

The direction of each row is the sign of the input's change in file order
(:func:`hydrajax.workflows.fitting.bench.sweep_direction`); the valve sees
x − x_b − h·direction."""

from ...effect_search import Effect, EffectParameter


def make(rated_input):
    return Effect("hysteresis", "sweep-direction-dependent null offset ±h",
                  (EffectParameter("h", "hysteresis", 0.0, -0.5 * rated_input, 0.5 * rated_input,
                                   0.01 * rated_input, "A", 0.0),))
