"""Fixed-displacement pump driven at a given speed."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields
from .base import AbstractTwoPortElement


class FixedDisplacementPump(AbstractTwoPortElement):
    """Q = D·ω − C_l·(P_out − P_in): the geometric delivery D·ω less the internal
    leakage, laminar in the pressure rise (Merritt, *Hydraulic Control Systems*,
    1967, on pumps and motors). D is per radian; a catalogue's displacement per
    revolution is 2π·D, and ω [rad/s] = 2π·n/60 for a speed n [rpm].

    Attributes:
        ports: the nodes at (inlet, outlet).
        displacement: D [m³/rad] (> 0).
        speed: ω [rad/s] (>= 0).
        leakage_coefficient: C_l [m³/(s·Pa)] (>= 0).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    displacement: ArrayLike
    speed: ArrayLike
    leakage_coefficient: ArrayLike = 0.0

    port_roles: ClassVar[tuple[str, ...]] = ("inlet", "outlet")
    units: ClassVar[dict] = {"displacement": "m^3/rad", "speed": "rad/s",
                             "leakage_coefficient": "m^3/(s Pa)"}

    def __check_init__(self):
        check_fields(self, positive=("displacement",),
                     nonnegative=("speed", "leakage_coefficient"))

    def flow(self, pressures, z=None):
        """Delivered flow Q [m³/s]."""
        return (self.displacement * self.speed
                - self.leakage_coefficient * (pressures[1] - pressures[0]))
