"""A plant whose bulk modulus follows a prescribed signal β(t)."""

from typing import ClassVar

import equinox as eqx

from ..components.inputs.base import AbstractSignal
from .base import AbstractPlantWrapper
from .valve_cylinder import ValveCylinderSystem


class VaryingBulkModulusSystem(AbstractPlantWrapper):
    """``plant`` with its cylinder's bulk modulus replaced by β(t) at every t.

    The state, outputs and failure conditions are those of ``plant``; only the
    continuity equations see β = ``bulk_modulus(t)`` instead of the constant
    ``plant.cylinder.bulk_modulus`` (e.g. rising oil temperature or entrained air).

    Attributes:
        plant: the constant-β system (its own β is ignored).
        bulk_modulus: β(t) [Pa], positive for every simulated t.
    """

    plant: ValveCylinderSystem
    bulk_modulus: AbstractSignal

    state_names: ClassVar[tuple[str, ...]] = ValveCylinderSystem.state_names
    state_units: ClassVar[tuple[str, ...]] = ValveCylinderSystem.state_units
    output_units: ClassVar[dict] = ValveCylinderSystem.output_units

    def at(self, t) -> ValveCylinderSystem:
        """The plant frozen at time t [s]."""
        return eqx.tree_at(lambda s: s.cylinder.bulk_modulus, self.plant,
                           self.bulk_modulus(t))

    def initial_state(self):
        return self.plant.initial_state()

    def vector_field(self, t, y):
        return self.at(t).vector_field(t, y)

    def state_scale(self):
        return self.plant.state_scale()

    def outputs(self, t, y):
        return self.plant.outputs(t, y)
