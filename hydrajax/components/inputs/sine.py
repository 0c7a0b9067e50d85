"""Sinusoidal signal x(t) = offset + amplitude·sin(2π f t + phase)."""

from typing import ClassVar

import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import nonnegative, positive
from .base import AbstractSignal


class Sine(AbstractSignal):
    """Attributes:
        amplitude: A [signal unit, e.g. m].
        frequency: f [Hz].
        phase: [rad].
        offset: [signal unit].
    """

    amplitude: ArrayLike
    frequency: ArrayLike
    phase: ArrayLike = 0.0
    offset: ArrayLike = 0.0

    units: ClassVar[dict] = {"amplitude": "signal", "frequency": "Hz", "phase": "rad",
                             "offset": "signal"}

    def __check_init__(self):
        nonnegative("Sine", "amplitude", self.amplitude, "signal unit")
        positive("Sine", "frequency", self.frequency, "Hz")

    def __call__(self, t):
        return self.offset + self.amplitude * jnp.sin(2 * jnp.pi * self.frequency * t + self.phase)
