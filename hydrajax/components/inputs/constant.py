"""Constant signal."""

from jaxtyping import ArrayLike

from .base import AbstractSignal


class Constant(AbstractSignal):
    """Attributes:
        value: [signal unit]."""

    value: ArrayLike

    def __call__(self, t):
        return self.value + 0.0 * t
