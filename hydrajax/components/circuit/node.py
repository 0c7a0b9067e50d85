"""Circuit nodes: lumped volumes whose pressure is a state, and fixed-pressure sources."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields
from .fluid import Fluid


class Node(eqx.Module):
    """A lumped volume of fluid (a manifold, a hose's dead volume, a chamber).

    Its pressure P is a state of the circuit, obeying continuity

        (V/β_eff(P) + C(P)) dP/dt = Σ q_in                       (2.7)

    where V is ``volume`` plus what the connected elements hold in the node (a
    cylinder chamber's V_i0 + d_i A_i x_p, eq. 2.8) and C the elements' extra
    compliance (an accumulator's gas).

    Attributes:
        fluid: the fluid (:class:`Fluid`).
        initial_pressure: P(t0) [Pa].
        volume: V [m³] (>= 0): the node's own volume besides what its elements
            hold; the total must be > 0 (checked when the circuit is built).
    """

    fluid: Fluid
    initial_pressure: ArrayLike
    volume: ArrayLike = 0.0

    units: ClassVar[dict] = {"initial_pressure": "Pa", "volume": "m^3"}

    def __check_init__(self):
        check_fields(self, nonnegative=("volume",))


class PressureSource(eqx.Module):
    """A node held at a given pressure: an ideal pump line or the tank (the
    thesis's supply P_S and return P_R). Its pressure is not a state; the flow
    into it is an output of the circuit.

    Attributes:
        pressure: [Pa].
    """

    pressure: ArrayLike

    units: ClassVar[dict] = {"pressure": "Pa"}
