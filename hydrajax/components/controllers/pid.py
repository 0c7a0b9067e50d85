"""PID position controller with velocity feed-forward (a conventional baseline)."""

from typing import ClassVar

import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..inputs.base import AbstractSignal
from ..inputs.derivatives import time_derivatives
from .base import AbstractTrackingController


class PIDController(AbstractTrackingController):
    """x_v = clip(K_P e_x + K_I z + K_D ė_x + ẋ_d/G_v, ±command_limit),

    with e_x = x_d − x_p, z = ∫e_x dt and G_v the velocity gain of the valve and
    cylinder at null, ẋ_p ≈ G_v x_v (G_v = K_q/A for the flow gain K_q). The
    integral z is a state of the closed loop: the measurement must be
    (x_p, ẋ_p, P_1, P_2, z), as supplied by
    :class:`~hydrajax.systems.integral_action.IntegralActionSystem`.

    Attributes:
        reference: x_d(t) [m].
        proportional_gain: K_P [m/m].
        integral_gain: K_I [m/(m·s)].
        derivative_gain: K_D [m/(m/s)] = [s].
        feedforward_gain: 1/G_v [s] (0 disables the feed-forward).
        command_limit: largest |x_v| commanded [m].
    """

    reference: AbstractSignal
    proportional_gain: ArrayLike
    integral_gain: ArrayLike
    derivative_gain: ArrayLike
    feedforward_gain: ArrayLike
    command_limit: ArrayLike

    units: ClassVar[dict] = {"proportional_gain": "1", "integral_gain": "1/s",
                             "derivative_gain": "s", "feedforward_gain": "s",
                             "command_limit": "m"}

    def __check_init__(self):
        check_fields(self, positive=("command_limit",),
                     nonnegative=("proportional_gain", "integral_gain", "derivative_gain",
                                  "feedforward_gain"))

    def spool_position(self, t, measurement, plant=None):
        xd, vd = time_derivatives(self.reference, t, 1)
        e, de = xd - measurement[0], vd - measurement[1]
        u = (self.proportional_gain * e + self.integral_gain * measurement[4]
             + self.derivative_gain * de + self.feedforward_gain * vd)
        return jnp.clip(u, -self.command_limit, self.command_limit)
