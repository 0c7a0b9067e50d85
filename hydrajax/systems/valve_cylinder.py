"""Valve + double-acting cylinder + load, with compressible chambers (eqs. 2.4–2.9, 3.4):
the thesis plant of Fig. 3.2, built from the circuit layer."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._checks import check
from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.circuit import (
    CylinderActuator,
    DirectionalValve,
    Fluid,
    Node,
    PressureSource,
    SensedController,
)
from ..components.circuit.cylinder import VELOCITY_SCALE_RATE as VELOCITY_SCALE_RATE
from ..components.controllers.base import AbstractController, OpenLoop
from ..components.inputs.base import AbstractSignal
from ..components.inputs.constant import Constant
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.valves.base import AbstractValve
from .base import AbstractSystem
from .circuit import Circuit

#: What a thesis controller measures, as states of :func:`valve_cylinder_circuit`.
SENSORS = ("cylinder.x_p", "cylinder.v_p", "chamber_1", "chamber_2")


def valve_cylinder_circuit(valve: AbstractValve, cylinder: DoubleActingCylinder,
                           load: MassSpringDamper, supply: Supply,
                           command: AbstractSignal | AbstractController,
                           initial_position=0.0, initial_velocity=0.0,
                           initial_pressures=None, fluid: Fluid | None = None) -> Circuit:
    """The valve–cylinder–load plant of thesis Fig. 3.2 (eqs. 2.4–2.9, 3.4) as a
    circuit: sources ``supply`` and ``tank``, chamber nodes ``chamber_1`` and
    ``chamber_2`` (their volumes are the cylinder's, their fluid has the
    cylinder's β and no cavitation floor, as in the thesis, unless ``fluid``
    is given; the cylinder's β is then unused), elements
    ``valve`` and ``cylinder``. ``command`` is the spool-position signal, or a
    feedback controller (the Chapter 5 loop), which then reads
    (x_p, ẋ_p, P_1, P_2) from the circuit (:data:`SENSORS`). States in the
    circuit's order: (P_1, P_2, x_p, ẋ_p)."""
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
    if fluid is None:
        fluid = Fluid(beta, vapour_pressure=-np.inf)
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


def swap_state_order(y):
    """(x_p, ẋ_p, P_1, P_2) ↔ (P_1, P_2, x_p, ẋ_p): the thesis's state order and
    the circuit's (the permutation is its own inverse)."""
    return jnp.concatenate([y[2:4], y[0:2]])


class ValveCylinderSystem(AbstractSystem):
    """The full nonlinear model: states y = (x_p [m], ẋ_p [m/s], P_1 [Pa], P_2 [Pa]).

        ẋ_p = v,  m v̇ = F − b v − k x_p,  F = A_1 P_1 − A_2 P_2 − F_f(v)
        (V_i/β) Ṗ_i = q_i(x_v, P) − d_i A_i v − d_i R_ip (P_1 − P_2)

    with x_v from ``controller`` and q_i from ``valve``. These are the
    equations of :func:`valve_cylinder_circuit` (a directional valve and a
    cylinder actuator between two chamber nodes): this class holds the
    components, the thesis's state order and the controller's measurement
    (x_p, ẋ_p, P_1, P_2), and evaluates the circuit with the spool held at the
    controller's command.

    Attributes:
        valve, cylinder, load, supply: the components.
        controller: the spool-position command (``OpenLoop(signal)`` or feedback).
        initial_position: x_p(0) [m], inside the stroke.
        initial_velocity: ẋ_p(0) [m/s].
        initial_pressures: (P_1(0), P_2(0)) [Pa]; default (P_S + P_R)/2 each.
    """

    valve: AbstractValve
    cylinder: DoubleActingCylinder
    load: MassSpringDamper
    supply: Supply
    controller: AbstractController
    initial_position: ArrayLike = 0.0
    initial_velocity: ArrayLike = 0.0
    initial_pressures: ArrayLike | None = None

    state_names: ClassVar[tuple[str, ...]] = ("x_p", "v_p", "P_1", "P_2")
    state_units: ClassVar[tuple[str, ...]] = ("m", "m/s", "Pa", "Pa")

    def __check_init__(self):
        stroke = self.cylinder.stroke
        check("ValveCylinderSystem", "initial_position", self.initial_position, "m",
              lambda a: np.abs(a) <= np.asarray(stroke) / 2,
              f"inside the stroke, |x_p| <= S/2 (S = {stroke} m)")

    def initial_state(self):
        if self.initial_pressures is None:
            mid = (self.supply.supply_pressure + self.supply.return_pressure) / 2
            p0 = jnp.stack([mid, mid])
        else:
            p0 = jnp.asarray(self.initial_pressures, float)
        return jnp.concatenate([jnp.stack([jnp.asarray(self.initial_position, float),
                                           jnp.asarray(self.initial_velocity, float)]), p0])

    def spool_position(self, t, y):
        return self.controller.spool_position(t, y, self)

    def circuit(self, spool_position=0.0) -> Circuit:
        """The plant as a circuit with the spool held at ``spool_position`` [m]."""
        return valve_cylinder_circuit(self.valve, self.cylinder, self.load, self.supply,
                                      Constant(spool_position))

    def vector_field(self, t, y):
        circuit = self.circuit(self.spool_position(t, y))
        return swap_state_order(circuit.vector_field(t, swap_state_order(y)))

    def state_scale(self):
        return swap_state_order(self.circuit().state_scale())

    def outputs(self, t, y):
        """x_v, the port flows Q_1 (into chamber 1) and Q_2 (out of chamber 2)
        of eqs. (2.4)–(2.5), Q_L = (Q_1 + Q_2)/2, P_L = P_1 − P_2 and the rod
        force F, eq. (2.9)."""
        out = self.circuit(self.spool_position(t, y)).outputs(t, swap_state_order(y))
        q1, q2 = out["valve.Q_A"], -out["valve.Q_B"]
        return {"x_v": out["valve.x_v"], "Q_1": q1, "Q_2": q2, "Q_L": (q1 + q2) / 2,
                "P_L": out["cylinder.P_L"], "F": out["cylinder.F"]}

    def out_of_stroke(self, y):
        """|x_p| > S/2. Never true for a constant-volume cylinder: eqs. (3.5)–(3.6)
        idealise the piston as staying near mid-stroke, so that model has no ends."""
        return self.circuit().out_of_stroke(swap_state_order(y))

    def pressure_out_of_range(self, y, margin):
        """A chamber pressure outside [P_R − margin, P_S + margin]: the range the
        valve's lands can hold it in (the thesis's chambers have no cavitation
        floor, so the lower bound is the return pressure)."""
        p = y[2:4]
        return jnp.any((p < self.supply.return_pressure - margin)
                       | (p > self.supply.supply_pressure + margin))

    output_units: ClassVar[dict] = {"x_v": "m", "Q_1": "m^3/s", "Q_2": "m^3/s",
                                    "Q_L": "m^3/s", "P_L": "Pa", "F": "N"}
