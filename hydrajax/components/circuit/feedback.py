"""A thesis controller closing a loop around a circuit's directional valve."""

import equinox as eqx
import jax.numpy as jnp

from ..controllers.base import AbstractController, AbstractTrackingController
from ..controllers.pid import PIDController


class SensedController(eqx.Module):
    """Commands a directional valve from measured circuit states.

    The controllers of the thesis (singular perturbation, eq. 5.11; the
    feedback-linearising baseline; PID with velocity feed-forward; open loop)
    read a measurement (x_p, ẋ_p, P_1, P_2). In a circuit those are states
    named by ``sensors`` (``("cylinder.x_p", "cylinder.v_p", "A", "B")``): the
    circuit evaluates the controller at every right-hand-side call and the
    valve's command signal is replaced by its output. The controller's own
    model (a :class:`~hydrajax.components.controllers.NominalPlant`) is what it
    believes; the circuit is what it drives.

    A PID controller carries the integral of its tracking error,
    z = ∫(x_d − x_p) dt [m·s], as a state of the circuit (``valve.z``, after
    the elements' states; z(0) = 0), and reads it as the fifth entry of its
    measurement, as in :class:`~hydrajax.systems.integral_action.IntegralActionSystem`.

    Attributes:
        controller: the controller.
        sensors: the circuit state for each entry of the controller's
            measurement (static); the first is the position it tracks.
    """

    controller: AbstractController
    sensors: tuple[str, ...] = eqx.field(static=True)

    @property
    def internal_state_names(self) -> tuple[str, ...]:
        """``("z",)`` for a PID controller, else none."""
        return ("z",) if isinstance(self.controller, PIDController) else ()

    @property
    def internal_state_units(self) -> tuple[str, ...]:
        return ("m s",) if isinstance(self.controller, PIDController) else ()

    def command(self, t, measurement, z=None):
        """x_v [m], given the sensed states and the controller's own states z."""
        if self.internal_state_names:
            measurement = jnp.concatenate([measurement, z])
        return self.controller.spool_position(t, measurement, None)

    def internal_rates(self, t, measurement, z):
        """dz/dt: x_d(t) − x_p for a PID controller."""
        if not self.internal_state_names:
            return z
        return jnp.reshape(self.controller.reference(t) - measurement[0], (1,))

    @property
    def tracks(self) -> bool:
        return isinstance(self.controller, AbstractTrackingController)
