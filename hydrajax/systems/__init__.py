"""Systems: components assembled into right-hand sides, plus derived quantities."""

from .base import AbstractPlantWrapper as AbstractPlantWrapper, AbstractSystem as AbstractSystem
from .circuit import Circuit as Circuit, CircuitError as CircuitError
from .incompressible import IncompressibleSystem as IncompressibleSystem
from .linear import (
    hydraulic_damping_ratio as hydraulic_damping_ratio,
    hydraulic_natural_frequency as hydraulic_natural_frequency,
    velocity_transfer_function as velocity_transfer_function,
)
from .valve_cylinder import (
    ValveCylinderSystem as ValveCylinderSystem,
    valve_cylinder_circuit as valve_cylinder_circuit,
)
from .varying_bulk_modulus import VaryingBulkModulusSystem as VaryingBulkModulusSystem
