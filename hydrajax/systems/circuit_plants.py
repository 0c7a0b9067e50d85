"""The thesis plants as circuits (thin named constructors over :class:`~.circuit.Circuit`)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.circuit import CylinderActuator, DirectionalValve, Fluid, Node, PressureSource
from ..components.controllers.base import OpenLoop
from ..components.inputs.base import AbstractSignal
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.valves.base import AbstractValve
from .circuit import Circuit
from .valve_cylinder import ValveCylinderSystem


def valve_cylinder_circuit(valve: AbstractValve, cylinder: DoubleActingCylinder,
                           load: MassSpringDamper, supply: Supply, command: AbstractSignal,
                           initial_position=0.0, initial_velocity=0.0,
                           initial_pressures=None) -> Circuit:
    """The open-loop valve–cylinder–load plant of thesis Fig. 3.2 (eqs. 2.4–2.9,
    3.4) as a circuit: sources ``supply`` and ``tank``, chamber nodes
    ``chamber_1`` and ``chamber_2`` (their volumes are the cylinder's, their
    fluid has the cylinder's β), elements ``valve`` and ``cylinder``. It
    integrates the same equations as :class:`ValveCylinderSystem` (the same
    solver steps; states in the circuit's order, node pressures first)."""
    beta = cylinder.bulk_modulus
    cyl = eqx.tree_at(lambda c: c.bulk_modulus, cylinder, None, is_leaf=lambda x: x is None)
    if initial_pressures is None:
        mid = (supply.supply_pressure + supply.return_pressure) / 2
        p1 = p2 = mid
    else:
        p1, p2 = jnp.asarray(initial_pressures)[..., 0], jnp.asarray(initial_pressures)[..., 1]
    fluid = Fluid(beta, vapour_pressure=-1e30)
    return Circuit(
        {"chamber_1": Node(fluid, p1), "chamber_2": Node(fluid, p2)},
        {"valve": DirectionalValve(("supply", "tank", "chamber_1", "chamber_2"), valve, command),
         "cylinder": CylinderActuator(("chamber_1", "chamber_2"), cyl, load,
                                      initial_position=initial_position,
                                      initial_velocity=initial_velocity)},
        rated_pressure=supply.supply_pressure,
        sources={"supply": PressureSource(supply.supply_pressure),
                 "tank": PressureSource(supply.return_pressure)})


def as_circuit(plant: ValveCylinderSystem) -> Circuit:
    """:func:`valve_cylinder_circuit` of an open-loop :class:`ValveCylinderSystem`."""
    if not isinstance(plant.controller, OpenLoop):
        raise TypeError(f"as_circuit: the plant's controller is a "
                        f"{type(plant.controller).__name__}; a circuit's valve takes an "
                        "open-loop command signal (OpenLoop)")
    return valve_cylinder_circuit(plant.valve, plant.cylinder, plant.load, plant.supply,
                                  plant.controller.signal, plant.initial_position,
                                  plant.initial_velocity, plant.initial_pressures)
