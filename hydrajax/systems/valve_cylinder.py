"""Valve + double-acting cylinder + load, with compressible chambers (eqs. 2.4–2.9, 3.4)."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._checks import check
from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.controllers.base import AbstractController
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.valves.base import AbstractValve
from .base import AbstractSystem


#: The velocity state is scaled by (S/2)·this rate [1/s]: a speed that crosses
#: half the stroke in 0.1 s. With positions scaled by S/2 and pressures by P_S,
#: a scalar atol then means the same to every state.
VELOCITY_SCALE_RATE = 10.0


class ValveCylinderSystem(AbstractSystem):
    """The full nonlinear model: states y = (x_p [m], ẋ_p [m/s], P_1 [Pa], P_2 [Pa]).

        ẋ_p = v,  m v̇ = F − b v − k x_p,  F = A_1 P_1 − A_2 P_2 − F_f(v)
        (V_i/β) Ṗ_i = q_i(x_v, P) − d_i A_i v − d_i R_ip (P_1 − P_2)

    with x_v from ``controller`` and q_i from ``valve``.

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

    def vector_field(self, t, y):
        x, v, p = y[0], y[1], y[2:4]
        xv = self.spool_position(t, y)
        q = self.valve.chamber_inflows(xv, p, self.supply)
        dp = self.cylinder.pressure_rates(x, v, p, q)
        a = self.load.acceleration(x, v, self.cylinder.net_force(p, v))
        return jnp.concatenate([jnp.stack([v, a]), dp])

    def state_scale(self):
        ps = self.supply.supply_pressure
        half = self.cylinder.stroke / 2
        return jnp.stack([half, half * VELOCITY_SCALE_RATE, ps, ps])

    def outputs(self, t, y):
        v, p = y[1], y[2:4]
        xv = self.spool_position(t, y)
        q1, q2 = self.valve.port_flows(xv, p, self.supply)
        return {
            "x_v": xv,
            "Q_1": q1,
            "Q_2": q2,
            "Q_L": (q1 + q2) / 2,
            "P_L": p[0] - p[1],
            "F": self.cylinder.net_force(p, v),
        }

    def out_of_stroke(self, y):
        """|x_p| > S/2. Never true for a constant-volume cylinder: eqs. (3.5)–(3.6)
        idealise the piston as staying near mid-stroke, so that model has no ends."""
        if self.cylinder.constant_volume:
            return jnp.zeros((), bool)
        return jnp.abs(y[0]) > self.cylinder.stroke / 2

    def pressure_out_of_range(self, y, margin):
        p = y[2:4]
        return jnp.any((p < self.supply.return_pressure - margin)
                       | (p > self.supply.supply_pressure + margin))

    output_units: ClassVar[dict] = {"x_v": "m", "Q_1": "m^3/s", "Q_2": "m^3/s",
                                    "Q_L": "m^3/s", "P_L": "Pa", "F": "N"}
