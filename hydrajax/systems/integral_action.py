"""A closed loop whose controller carries the integral of the tracking error."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp

from ..components.controllers.base import OpenLoop
from ..components.inputs.base import AbstractSignal
from ..components.inputs.constant import Constant
from .base import AbstractPlantWrapper
from .valve_cylinder import VELOCITY_SCALE_RATE, ValveCylinderSystem


class IntegralActionSystem(AbstractPlantWrapper):
    """``plant`` augmented with z = ∫(x_d − x_p) dt: y = (x_p, ẋ_p, P_1, P_2, z).

    The plant's controller receives the whole augmented state as its
    measurement (e.g. :class:`~hydrajax.components.controllers.pid.PIDController`);
    the plant's own equations are used unchanged, with the spool held at the
    controller's command during each evaluation. z(0) = 0.

    Attributes:
        plant: the closed loop (its controller reads 5 states).
        reference: x_d(t) [m] whose error is integrated.
    """

    plant: ValveCylinderSystem
    reference: AbstractSignal

    state_names: ClassVar[tuple[str, ...]] = ValveCylinderSystem.state_names + ("z",)
    state_units: ClassVar[tuple[str, ...]] = ValveCylinderSystem.state_units + ("m s",)
    output_units: ClassVar[dict] = ValveCylinderSystem.output_units

    def _frozen(self, t, y):
        xv = self.plant.controller.spool_position(t, y, self.plant)
        return eqx.tree_at(lambda s: s.controller, self.plant, OpenLoop(Constant(xv)))

    def initial_state(self):
        return jnp.concatenate([self.plant.initial_state(), jnp.zeros(1)])

    def vector_field(self, t, y):
        dy = self._frozen(t, y).vector_field(t, y[:4])
        return jnp.concatenate([dy, jnp.stack([self.reference(t) - y[0]])])

    def state_scale(self):
        s = self.plant.state_scale()
        return jnp.concatenate([s, jnp.stack([s[0] / VELOCITY_SCALE_RATE])])

    def outputs(self, t, y):
        return self._frozen(t, y).outputs(t, y[:4])

    def plant_state(self, y):
        return y[:4]
