"""The thesis plants as circuits (thin named constructors over :class:`~.circuit.Circuit`)."""

from __future__ import annotations

from .circuit import Circuit
from .integral_action import IntegralActionSystem
from .valve_cylinder import ValveCylinderSystem, valve_cylinder_circuit


def as_circuit(plant: ValveCylinderSystem | IntegralActionSystem) -> Circuit:
    """:func:`valve_cylinder_circuit` of a :class:`ValveCylinderSystem` (open loop or
    closed), or of an :class:`IntegralActionSystem` (the PID loop: the circuit
    carries the error integral as ``valve.z``): the whole loop as one circuit,
    states in the circuit's order."""
    if isinstance(plant, IntegralActionSystem):
        plant = plant.plant
    return valve_cylinder_circuit(plant.valve, plant.cylinder, plant.load, plant.supply,
                                  plant.controller, plant.initial_position,
                                  plant.initial_velocity, plant.initial_pressures)
