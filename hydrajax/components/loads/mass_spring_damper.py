"""Mass–spring–damper load m ẍ + b ẋ + k x = F (thesis eq. 5.12a)."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import nonnegative, positive


class MassSpringDamper(eqx.Module):
    """Load driven by the piston force F. A pure mass is ``damping = stiffness = 0``.

    Attributes:
        mass: m, piston plus load [kg].
        damping: b [N·s/m].
        stiffness: k [N/m] (spring force −k x_p about mid-stroke).
    """

    mass: ArrayLike
    damping: ArrayLike = 0.0
    stiffness: ArrayLike = 0.0

    units: ClassVar[dict] = {"mass": "kg", "damping": "N s/m", "stiffness": "N/m"}

    def __check_init__(self):
        positive("MassSpringDamper", "mass", self.mass, "kg")
        nonnegative("MassSpringDamper", "damping", self.damping, "N s/m")
        nonnegative("MassSpringDamper", "stiffness", self.stiffness, "N/m")

    def acceleration(self, x, v, force):
        """ẍ = (F − b ẋ − k x)/m [m/s²]."""
        return (force - self.damping * v - self.stiffness * x) / self.mass
