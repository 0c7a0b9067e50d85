"""Time derivatives of a signal by forward-mode automatic differentiation."""

import jax
import jax.numpy as jnp

from .base import AbstractSignal


def time_derivatives(signal: AbstractSignal, t, order: int = 2):
    """(s(t), ṡ(t), …, s⁽ᵒʳᵈᵉʳ⁾(t)) of a signal, exact to round-off.

    Nested forward-mode derivatives (``jax.jvp``) of ``signal(t)``; for a
    piecewise polynomial (:class:`CubicSplineSignal`) they are the derivatives of
    the piece that contains ``t``. Units: [signal unit]/sⁿ for the n-th entry.

    Args:
        signal: any signal differentiable in t.
        t: time [s] (scalar).
        order: highest derivative wanted (>= 0, static).
    """
    if not (isinstance(order, int) and order >= 0):
        raise ValueError(f"time_derivatives(order={order!r}): order must be an integer >= 0")
    t = jnp.asarray(t, float)

    def nth(n):
        fn = signal
        for _ in range(n):
            fn = (lambda g: lambda s: jax.jvp(g, (s,), (jnp.ones_like(s),))[1])(fn)
        return fn

    return tuple(nth(n)(t) for n in range(order + 1))
