"""Saturation function u(x, ε, L) of the unified valve model (thesis eq. 2.3)."""

import jax.numpy as jnp


def saturation(x, lap, stroke):
    """Open length of one valve land, eq. (2.3).

    ``u = 0`` for ``x <= -lap``, ``x + lap`` for ``-lap < x < stroke - lap`` and
    ``stroke`` for ``x >= stroke - lap``: i.e. ``clip(x + lap, 0, stroke)``.

    Args:
        x: spool position [m] (signed so that positive opens this land).
        lap: ε, the land's lap at neutral [m]; positive = underlap, negative = overlap.
        stroke: L, the spool stroke at which the port is fully open [m].
    """
    return jnp.clip(x + lap, 0.0, stroke)
