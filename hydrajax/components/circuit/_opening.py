"""Linear opening ramp shared by the pressure-operated valves."""

import jax.numpy as jnp


def pressure_opening(excess, opening_range):
    """Fractional opening s ∈ [0, 1] of a valve whose control pressure exceeds its
    setting by ``excess`` [Pa]: s = clip(excess/Δp_o, 0, 1), a linear ramp from
    closed at the setting to fully open Δp_o [Pa] above it (the "smooth opening
    gradient" of a cracking valve; the flow is continuous in pressure)."""
    return jnp.clip(excess / opening_range, 0.0, 1.0)
