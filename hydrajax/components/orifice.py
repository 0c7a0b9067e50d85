"""Turbulent orifice pressure factor sgn(ΔP)|ΔP|^½ with optional laminar transition."""

import jax.numpy as jnp


def orifice_pressure_factor(dp, transition_pressure=0.0):
    """sgn(Δp)·|Δp|^½ [Pa^½], the pressure dependence of eqs. (2.1), (4.4), (5.2).

    With ``transition_pressure`` p_t > 0 [Pa] the law is regularised to
    ``Δp / (Δp² + p_t²)^¼``: linear (laminar-like, slope p_t^-½) for |Δp| ≪ p_t
    and the square-root law for |Δp| ≫ p_t; at |Δp| = p_t the flow is 2^-¼ ≈ 0.84
    of the turbulent value. ``p_t = 0`` (the default) is the thesis model exactly.
    At exactly Δp = 0 with p_t = 0 the derivative is infinite; it is returned as 0
    so that gradients stay finite on that measure-zero set.
    """
    zero = dp == 0.0
    dp_safe = jnp.where(zero, 1.0, dp)
    exact = jnp.where(zero, 0.0, jnp.sign(dp_safe) * jnp.sqrt(jnp.abs(dp_safe)))
    regular = transition_pressure > 0.0
    pt_safe = jnp.where(regular, transition_pressure, 1.0)
    smooth = dp / (dp * dp + pt_safe * pt_safe) ** 0.25
    return jnp.where(regular, smooth, exact)
