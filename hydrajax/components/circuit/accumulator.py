"""Gas-charged accumulator: a compliance p·V_g^n = const above its precharge."""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from .base import AbstractElement


class GasAccumulator(AbstractElement):
    """A bladder or piston accumulator on one node. The gas (volume V_0 at the
    precharge p_0) is compressed polytropically once the node pressure P
    exceeds p_0; below it the accumulator is empty of fluid:

        V_g = V_0 ((p_0 + p_a)/(P̃ + p_a))^{1/n},   V_f = V_0 − V_g
        C(P) = dV_f/dP = V_g/(n (P̃ + p_a)) · dP̃/dP

    with absolute pressures in the gas law (circuit pressures are gauge) and
    P̃ = p_0 + w·ln(1 + e^{(P − p_0)/w}) the node pressure floored smoothly at
    the precharge. The sharp law (P̃ = max(P, p_0)) makes the compliance jump
    from 0 to V_0/(n (p_0 + p_a)) when the gas starts to compress; a solver
    steps through that jump, but the sensitivities of the solution to p_0 then
    miss the moving jump (autodiff differentiates the right-hand side, not the
    crossing time): measured, ∂P/∂p_0 came out −0.02 against +1.0 by finite
    differences. The smooth floor of width w (``precharge_width``, 0.1 bar by
    default, far below any precharge) keeps C continuous and the fluid volume
    its exact integral.

    n = 1 is isothermal (slow cycles), n = 1.4 adiabatic (fast). The
    accumulator holds no state of its own: the fluid it holds is a function of
    the node pressure, and it adds C(P) to the node's compliance (its inlet
    resistance is neglected; put an orifice and a node in front of it to model
    one).

    Attributes:
        ports: (the node it is on,).
        gas_volume: V_0 [m³] (> 0), the gas volume at precharge (the size).
        precharge_pressure: p_0 [Pa gauge] (> 0).
        polytropic_exponent: n [-] (>= 1).
        atmospheric_pressure: p_a [Pa] (> 0).
        precharge_width: w [Pa] (> 0).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    gas_volume: ArrayLike
    precharge_pressure: ArrayLike
    polytropic_exponent: ArrayLike = 1.4
    atmospheric_pressure: ArrayLike = 101325.0
    precharge_width: ArrayLike = 1.0e4

    port_roles: ClassVar[tuple[str, ...]] = ("port",)
    units: ClassVar[dict] = {"gas_volume": "m^3", "precharge_pressure": "Pa",
                             "polytropic_exponent": "1", "atmospheric_pressure": "Pa",
                             "precharge_width": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("gas_volume", "precharge_pressure", "atmospheric_pressure",
                                     "precharge_width"))
        check("GasAccumulator", "polytropic_exponent", self.polytropic_exponent, "1",
              lambda a: a >= 1, ">= 1 (1 isothermal, 1.4 adiabatic)")

    def _floored(self, pressure):
        """(P̃, dP̃/dP)."""
        w = self.precharge_width
        z = (pressure - self.precharge_pressure) / w
        return self.precharge_pressure + w * jnp.logaddexp(0.0, z), jax.nn.sigmoid(z)

    def gas_state(self, pressure):
        """(V_g [m³], gas pressure P̃ [Pa gauge]) at node pressure P."""
        p0a = self.precharge_pressure + self.atmospheric_pressure
        pg, _ = self._floored(pressure)
        vg = self.gas_volume * (p0a / (pg + self.atmospheric_pressure)) ** (
            1.0 / self.polytropic_exponent)
        return vg, pg

    def fluid_volume(self, pressure):
        """V_f [m³], the fluid the accumulator holds."""
        return self.gas_volume - self.gas_state(pressure)[0]

    def rates(self, t, pressures, z):
        return jnp.zeros((1,)), z

    def port_compliances(self, pressures):
        vg, pg = self.gas_state(pressures[0])
        _, slope = self._floored(pressures[0])
        c = vg / (self.polytropic_exponent * (pg + self.atmospheric_pressure)) * slope
        return jnp.reshape(c, (1,))

    def outputs(self, t, pressures, z):
        vg, pg = self.gas_state(pressures[0])
        return {"V_fluid": self.gas_volume - vg, "P_gas": pg}

    output_units: ClassVar[dict] = {"V_fluid": "m^3", "P_gas": "Pa"}
