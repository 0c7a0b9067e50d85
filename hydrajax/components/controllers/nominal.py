"""The nominal plant model a model-based controller carries (no bulk modulus).

The force equation (5.2) of the thesis, written in hydrajax's convention
(x_p from mid-stroke, V_i = V_i0 + d_i A_i x_p, d = (+1, −1)):

    (1/β) Ḟ = f(x_p, ẋ_p, P_1, P_2) + g(x_p, P_1, P_2) x_v,   F = A_1 P_1 − A_2 P_2,

    f = −ẋ_p (A_1²/V_1 + A_2²/V_2) − R_ip (P_1 − P_2)(A_1/V_1 + A_2/V_2)       (5.3)
    g = α [A_1/V_1 φ(P_S − P_1) + A_2/V_2 φ(P_2 − P_R)]   for x_v >= 0
        α [A_1/V_1 φ(P_1 − P_R) + A_2/V_2 φ(P_S − P_2)]   for x_v < 0          (5.4)

with φ(Δp) = sgn(Δp)|Δp|^½. This is exactly the continuity equation of
:class:`~hydrajax.components.actuators.cylinder.DoubleActingCylinder` fed by a
critically centred :class:`~hydrajax.components.valves.proportional.UnifiedProportionalValve`
inside its stroke (|x_v| < L). (The thesis writes V_2 = V_20 + A_2(S − x_p) with
x_p from the cap end; that is the same model after x_p → x_p + S/2.)
"""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from ..actuators.cylinder import DoubleActingCylinder
from ..loads.mass_spring_damper import MassSpringDamper
from ..orifice import orifice_pressure_factor
from ..supply import Supply
from ..valves.base import CHAMBER_DIRECTION
from ..valves.proportional import UnifiedProportionalValve


class NominalPlant(eqx.Module):
    """Geometry, valve and load parameters assumed by a model-based controller.

    Deliberately holds no bulk modulus: β enters only the plant.

    Attributes:
        areas: (A_1, A_2) piston areas [m²].
        volumes: (V_10, V_20) chamber volumes at mid-stroke, lines included [m³].
        leakage_coefficient: R_ip, cross-piston leakage [m³/(s·Pa)].
        flow_coefficient: α of the critically centred valve [m²/(s·Pa^½)].
        supply_pressure: P_S [Pa].
        return_pressure: P_R [Pa].
        mass: m [kg].
        damping: b [N·s/m].
        stiffness: k [N/m].
    """

    areas: ArrayLike = eqx.field(converter=jnp.asarray)
    volumes: ArrayLike = eqx.field(converter=jnp.asarray)
    leakage_coefficient: ArrayLike
    flow_coefficient: ArrayLike
    supply_pressure: ArrayLike
    return_pressure: ArrayLike
    mass: ArrayLike
    damping: ArrayLike
    stiffness: ArrayLike

    units: ClassVar[dict] = {
        "areas": "m^2", "volumes": "m^3", "leakage_coefficient": "m^3/(s Pa)",
        "flow_coefficient": "m^2/(s Pa^0.5)", "supply_pressure": "Pa",
        "return_pressure": "Pa", "mass": "kg", "damping": "N s/m", "stiffness": "N/m",
    }

    def __check_init__(self):
        check_fields(self, positive=("areas", "volumes", "flow_coefficient", "mass"),
                     nonnegative=("leakage_coefficient", "return_pressure", "damping",
                                  "stiffness"),
                     pairs=("areas", "volumes"), pair_order="(chamber 1, chamber 2)")
        name = "NominalPlant"
        check(name, "supply_pressure", self.supply_pressure, "Pa",
              lambda a: a > np.asarray(self.return_pressure, dtype=float),
              f"> return_pressure={self.return_pressure} Pa")

    @classmethod
    def from_components(cls, valve: UnifiedProportionalValve, cylinder: DoubleActingCylinder,
                        load: MassSpringDamper, supply: Supply):
        """Copy the nominal values from plant components — every one but β."""
        return cls(cylinder.areas, cylinder.volumes, cylinder.leakage_coefficient,
                   valve.flow_coefficient, supply.supply_pressure, supply.return_pressure,
                   load.mass, load.damping, load.stiffness)

    def chamber_volumes(self, x):
        """(V_1, V_2) = V_i0 + d_i A_i x_p [m³]."""
        return self.volumes + CHAMBER_DIRECTION * self.areas * x

    def force(self, pressures):
        """F = A_1 P_1 − A_2 P_2 [N]."""
        return jnp.sum(CHAMBER_DIRECTION * self.areas * pressures)

    def drift(self, x, v, pressures):
        """f of eq. (5.3) [m²/s]."""
        a_over_v = self.areas / self.chamber_volumes(x)
        return (-v * jnp.sum(self.areas * a_over_v)
                - self.leakage_coefficient * (pressures[0] - pressures[1]) * jnp.sum(a_over_v))

    def input_gains(self, x, pressures):
        """(g₊, g₋): g of eq. (5.4) for x_v >= 0 and x_v < 0 [m/s] (per metre of spool)."""
        a_over_v = self.areas / self.chamber_volumes(x)
        p1, p2 = pressures[0], pressures[1]
        ps, pr = self.supply_pressure, self.return_pressure
        phi = orifice_pressure_factor
        g_pos = self.flow_coefficient * (a_over_v[0] * phi(ps - p1) + a_over_v[1] * phi(p2 - pr))
        g_neg = self.flow_coefficient * (a_over_v[0] * phi(p1 - pr) + a_over_v[1] * phi(ps - p2))
        return g_pos, g_neg

    def load_acceleration(self, x, v, force):
        """ẍ_p = (F − b ẋ_p − k x_p)/m [m/s²] (the load model, eq. 5.12a)."""
        return (force - self.damping * v - self.stiffness * x) / self.mass

    def spool_for_rate(self, numerator, x, pressures, command_limit):
        """x_v solving f + g x_v = f + numerator, i.e. x_v = numerator/g [m].

        g depends on the sign of x_v (5.4); since g > 0 while both pressures are
        inside (P_R, P_S), sgn x_v = sgn(numerator), so the branch is chosen from
        the sign of the numerator. The result is clipped to ±``command_limit``;
        where g <= 0 (a chamber at or beyond a supply rail: the valve has no
        authority in that direction) the command is ±``command_limit`` with the
        sign of the numerator."""
        g_pos, g_neg = self.input_gains(x, pressures)
        g = jnp.where(numerator >= 0, g_pos, g_neg)
        ok = g > 0
        raw = numerator / jnp.where(ok, g, 1.0)
        return jnp.where(ok, jnp.clip(raw, -command_limit, command_limit),
                         jnp.sign(numerator) * command_limit)
