"""A thesis controller closing a loop around a circuit's directional valve."""

import equinox as eqx

from ..controllers.base import AbstractController, AbstractTrackingController
from ..controllers.pid import PIDController


class SensedController(eqx.Module):
    """Commands a directional valve from measured circuit states.

    The controllers of the thesis (singular perturbation, eq. 5.11; the
    feedback-linearising baseline; open loop) read a measurement
    (x_p, ẋ_p, P_1, P_2). In a circuit those are states named by ``sensors``
    (``("cylinder.x_p", "cylinder.v_p", "A", "B")``): the circuit evaluates
    the controller at every right-hand-side call and the valve's command signal
    is replaced by its output. The controller's own model (a
    :class:`~hydrajax.components.controllers.NominalPlant`) is what it
    believes; the circuit is what it drives.

    Attributes:
        controller: the controller.
        sensors: the circuit state for each entry of the controller's
            measurement (static).
    """

    controller: AbstractController
    sensors: tuple[str, ...] = eqx.field(static=True)

    def __check_init__(self):
        if isinstance(self.controller, PIDController):
            raise TypeError("SensedController(controller=PIDController(...)): the PID "
                            "controller needs its integral state, which a circuit does not "
                            "carry yet; use the singular-perturbation or feedback-linearising "
                            "controller, or the hand-written loop (IntegralActionSystem)")

    def command(self, t, measurement):
        """x_v [m]."""
        return self.controller.spool_position(t, measurement, None)

    @property
    def tracks(self) -> bool:
        return isinstance(self.controller, AbstractTrackingController)
