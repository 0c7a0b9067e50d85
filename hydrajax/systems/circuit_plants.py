"""The thesis plants as circuits (thin named constructors over :class:`~.circuit.Circuit`)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.circuit import (
    CylinderActuator,
    DirectionalValve,
    Fluid,
    Node,
    PressureSource,
    SensedController,
)
from ..components.controllers.base import AbstractController, OpenLoop
from ..components.inputs.constant import Constant
from ..components.inputs.base import AbstractSignal
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.valves.base import AbstractValve
from .circuit import Circuit
from .integral_action import IntegralActionSystem
from .valve_cylinder import ValveCylinderSystem


def valve_cylinder_circuit(valve: AbstractValve, cylinder: DoubleActingCylinder,
                           load: MassSpringDamper, supply: Supply,
                           command: AbstractSignal | AbstractController,
                           initial_position=0.0, initial_velocity=0.0,
                           initial_pressures=None) -> Circuit:
    """The valve–cylinder–load plant of thesis Fig. 3.2 (eqs. 2.4–2.9, 3.4) as a
    circuit: sources ``supply`` and ``tank``, chamber nodes ``chamber_1`` and
    ``chamber_2`` (their volumes are the cylinder's, their fluid has the
    cylinder's β and no cavitation floor, as in the thesis), elements
    ``valve`` and ``cylinder``. ``command`` is the spool-position signal, or a
    feedback controller (the Chapter 5 loop), which then reads
    (x_p, ẋ_p, P_1, P_2) from the circuit. It integrates the same equations as
    :class:`ValveCylinderSystem` (states in the circuit's order, node pressures
    first)."""
    beta = cylinder.bulk_modulus
    cyl = eqx.tree_at(lambda c: c.bulk_modulus, cylinder, None, is_leaf=lambda x: x is None)
    if initial_pressures is None:
        mid = (supply.supply_pressure + supply.return_pressure) / 2
        p1 = p2 = mid
    else:
        p1, p2 = jnp.asarray(initial_pressures)[..., 0], jnp.asarray(initial_pressures)[..., 1]
    controllers = {}
    if isinstance(command, OpenLoop):
        command = command.signal
    if isinstance(command, AbstractController):
        controllers["valve"] = SensedController(command, SENSORS)
        command = Constant(0.0)  # replaced by the controller's output
    fluid = Fluid(beta, vapour_pressure=-1e30)
    return Circuit(
        {"chamber_1": Node(fluid, p1), "chamber_2": Node(fluid, p2)},
        {"valve": DirectionalValve(("supply", "tank", "chamber_1", "chamber_2"), valve, command),
         "cylinder": CylinderActuator(("chamber_1", "chamber_2"), cyl, load,
                                      initial_position=initial_position,
                                      initial_velocity=initial_velocity)},
        rated_pressure=supply.supply_pressure,
        sources={"supply": PressureSource(supply.supply_pressure),
                 "tank": PressureSource(supply.return_pressure)},
        controllers=controllers)


#: What a thesis controller measures, as states of :func:`valve_cylinder_circuit`.
SENSORS = ("cylinder.x_p", "cylinder.v_p", "chamber_1", "chamber_2")


def as_circuit(plant: ValveCylinderSystem | IntegralActionSystem) -> Circuit:
    """:func:`valve_cylinder_circuit` of a :class:`ValveCylinderSystem` (open loop or
    closed), or of an :class:`IntegralActionSystem` (the PID loop: the circuit
    carries the error integral as ``valve.z``)."""
    if isinstance(plant, IntegralActionSystem):
        plant = plant.plant
    return valve_cylinder_circuit(plant.valve, plant.cylinder, plant.load, plant.supply,
                                  plant.controller, plant.initial_position,
                                  plant.initial_velocity, plant.initial_pressures)
