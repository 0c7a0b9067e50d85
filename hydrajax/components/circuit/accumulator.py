"""Gas-charged accumulator: a compliance p·V_g^n = const above its precharge."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from .base import AbstractElement


class GasAccumulator(AbstractElement):
    """A bladder or piston accumulator on one node. The gas (volume V_0 at the
    precharge p_0) is compressed polytropically once the node pressure P
    exceeds p_0; below it the accumulator is empty of fluid:

        V_g = V_0 ((p_0 + p_a)/(P + p_a))^{1/n}   (P > p_0),  V_g = V_0 otherwise
        V_f = V_0 − V_g,   C(P) = dV_f/dP = V_g/(n (P + p_a))

    with absolute pressures P + p_a in the gas law (circuit pressures are
    gauge). n = 1 is isothermal (slow cycles), n = 1.4 adiabatic (fast); the
    accumulator holds no state of its own: the fluid it holds is a function of
    the node pressure, and it adds C(P) to the node's compliance (the
    accumulator's inlet resistance is neglected; add an orifice node in front
    of it to model one).

    Attributes:
        ports: (the node it is on,).
        gas_volume: V_0 [m³] (> 0), the gas volume at precharge (the size).
        precharge_pressure: p_0 [Pa gauge] (> 0).
        polytropic_exponent: n [-] (>= 1).
        atmospheric_pressure: p_a [Pa] (> 0).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    gas_volume: ArrayLike
    precharge_pressure: ArrayLike
    polytropic_exponent: ArrayLike = 1.4
    atmospheric_pressure: ArrayLike = 101325.0

    port_roles: ClassVar[tuple[str, ...]] = ("port",)
    units: ClassVar[dict] = {"gas_volume": "m^3", "precharge_pressure": "Pa",
                             "polytropic_exponent": "1", "atmospheric_pressure": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("gas_volume", "precharge_pressure", "atmospheric_pressure"))
        check("GasAccumulator", "polytropic_exponent", self.polytropic_exponent, "1",
              lambda a: a >= 1, ">= 1 (1 isothermal, 1.4 adiabatic)")

    def gas_state(self, pressure):
        """(V_g [m³], gas pressure [Pa gauge]) at node pressure P."""
        p0a = self.precharge_pressure + self.atmospheric_pressure
        pa = jnp.maximum(pressure, self.precharge_pressure) + self.atmospheric_pressure
        vg = self.gas_volume * (p0a / pa) ** (1.0 / self.polytropic_exponent)
        return vg, pa - self.atmospheric_pressure

    def fluid_volume(self, pressure):
        """V_f [m³], the fluid the accumulator holds."""
        return self.gas_volume - self.gas_state(pressure)[0]

    def rates(self, t, pressures, z):
        return jnp.zeros((1,)), z

    def port_compliances(self, pressures):
        p = pressures[0]
        vg, _ = self.gas_state(p)
        c = vg / (self.polytropic_exponent * (p + self.atmospheric_pressure))
        return jnp.reshape(jnp.where(p > self.precharge_pressure, c, 0.0), (1,))

    def outputs(self, t, pressures, z):
        vg, pg = self.gas_state(pressures[0])
        return {"V_fluid": self.gas_volume - vg, "P_gas": pg}

    output_units: ClassVar[dict] = {"V_fluid": "m^3", "P_gas": "Pa"}
