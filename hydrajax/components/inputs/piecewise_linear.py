"""Piecewise-linear signal through knots: the command as a first-order hold."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..._checks import check
from .base import AbstractSignal


class PiecewiseLinearSignal(AbstractSignal):
    """x(t) linear between the knots (t_j, x_j), held constant outside them.

    What a controller that ramps its output from one sample's value to the next
    (a first-order hold) puts out; a record's command between samples is
    otherwise unknown (:class:`~.cubic_spline.CubicSplineSignal` is the smooth
    alternative). Continuous, with a kink at every knot: a fixed-step solver
    whose steps end on the knots integrates it at full order.

    Attributes:
        knot_times: t_j, strictly increasing [s], shape (n,), n >= 2.
        knot_values: x_j [signal unit, e.g. m], shape (n,).
    """

    knot_times: Array
    knot_values: Array

    units: ClassVar[dict] = {"knot_times": "s", "knot_values": "signal"}

    def __check_init__(self):
        name = "PiecewiseLinearSignal"
        check(name, "knot_times", self.knot_times, "s",
              lambda a: a.ndim == 1 and a.shape[0] >= 2 and np.all(np.diff(a) > 0),
              "a 1-D strictly increasing array of at least 2 knots")
        check(name, "knot_values", self.knot_values, "signal unit",
              lambda a: a.shape == np.shape(self.knot_times), "the same shape as knot_times")

    def __call__(self, t):
        return jnp.interp(t, self.knot_times, self.knot_values)
