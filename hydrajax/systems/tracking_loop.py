"""A closed loop that also reports its tracking error as an output."""

from typing import ClassVar


from ..components.inputs.base import AbstractSignal
from .base import AbstractPlantWrapper, AbstractSystem
from .valve_cylinder import ValveCylinderSystem


class TrackingLoop(AbstractPlantWrapper):
    """``plant`` (any system whose first state is x_p) with the outputs of the plant
    plus ``reference`` = x_d(t) [m] and ``tracking_error`` = x_p − x_d(t) [m].

    Attributes:
        plant: the closed loop, e.g. a ``ValveCylinderSystem`` with a tracking
            controller, or an ``IntegralActionSystem``.
        reference: x_d(t) [m].
    """

    plant: AbstractSystem
    reference: AbstractSignal

    state_names: ClassVar[tuple[str, ...]] = ValveCylinderSystem.state_names
    output_units: ClassVar[dict] = {**ValveCylinderSystem.output_units,
                                    "reference": "m", "tracking_error": "m"}

    def initial_state(self):
        return self.plant.initial_state()

    def vector_field(self, t, y):
        return self.plant.vector_field(t, y)

    def state_scale(self):
        return self.plant.state_scale()

    def outputs(self, t, y):
        xd = self.reference(t)
        return {**self.plant.outputs(t, y), "reference": xd,
                "tracking_error": y[0] - xd}
