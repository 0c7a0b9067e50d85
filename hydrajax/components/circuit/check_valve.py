"""Check valve: flow inlet → outlet once the pressure difference exceeds the cracking pressure."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..orifice import orifice_pressure_factor
from ._opening import pressure_opening
from .base import AbstractTwoPortElement


class CheckValve(AbstractTwoPortElement):
    """A spring-loaded poppet that opens with the pressure difference:

        Δp = P_in − P_out,  s = clip((Δp − p_c)/Δp_o, 0, 1),  Q = K s φ(Δp)

    (the quasi-static poppet of a check valve: the opening grows linearly from
    the cracking pressure p_c to full opening Δp_o above it, so the flow is
    continuous; Merritt, *Hydraulic Control Systems*, 1967, on poppet valves).
    No reverse flow: s = 0 for Δp <= p_c.

    Attributes:
        ports: the nodes at (inlet, outlet).
        flow_coefficient: K, fully open [m³/(s·Pa^½)] (> 0).
        cracking_pressure: p_c [Pa] (>= 0).
        opening_range: Δp_o [Pa] (> 0).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    flow_coefficient: ArrayLike
    cracking_pressure: ArrayLike = 0.0
    opening_range: ArrayLike = 1.0e5

    port_roles: ClassVar[tuple[str, ...]] = ("inlet", "outlet")
    units: ClassVar[dict] = {"flow_coefficient": "m^3/(s Pa^0.5)", "cracking_pressure": "Pa",
                             "opening_range": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient", "opening_range"),
                     nonnegative=("cracking_pressure",))

    def flow(self, pressures, z=None):
        dp = pressures[0] - pressures[1]
        s = pressure_opening(dp - self.cracking_pressure, self.opening_range)
        return self.flow_coefficient * s * orifice_pressure_factor(dp)
