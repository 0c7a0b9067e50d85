"""Fixed orifice between two nodes: Q = K·φ(P_a − P_b) (the law of eqs. 2.1, 4.4)."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..orifice import orifice_pressure_factor
from .base import AbstractTwoPortElement


class FixedOrifice(AbstractTwoPortElement):
    """A restriction of fixed area: Q_ab = K φ(P_a − P_b), φ(Δp) = sgn(Δp)|Δp|^½,
    with the optional laminar transition of :func:`orifice_pressure_factor`.
    K = C_d A √(2/ρ) for an orifice of area A and discharge coefficient C_d.

    Ports: ``a``, ``b``; Q_ab flows from a to b.

    Attributes:
        ports: (node at a, node at b).
        flow_coefficient: K [m³/(s·Pa^½)] (> 0).
        transition_pressure: laminar-transition pressure [Pa] (0 = turbulent law).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    flow_coefficient: ArrayLike
    transition_pressure: ArrayLike = 0.0

    port_roles: ClassVar[tuple[str, ...]] = ("a", "b")
    units: ClassVar[dict] = {"flow_coefficient": "m^3/(s Pa^0.5)", "transition_pressure": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient",), nonnegative=("transition_pressure",))

    def flow(self, pressures, z=None):
        """Q_ab [m³/s]."""
        return self.flow_coefficient * orifice_pressure_factor(
            pressures[0] - pressures[1], self.transition_pressure)
