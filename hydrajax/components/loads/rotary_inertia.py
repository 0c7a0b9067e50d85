"""Rotary inertia with viscous damping: J ω̇ = T − b ω − T_load."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields


class RotaryInertia(eqx.Module):
    """Load on a motor shaft (the rotary counterpart of
    :class:`~hydrajax.components.MassSpringDamper`).

    Attributes:
        inertia: J, motor plus load [kg·m²] (> 0).
        damping: b [N·m·s/rad] (>= 0).
    """

    inertia: ArrayLike
    damping: ArrayLike = 0.0

    units: ClassVar[dict] = {"inertia": "kg m^2", "damping": "N m s/rad"}

    def __check_init__(self):
        check_fields(self, positive=("inertia",), nonnegative=("damping",))

    def acceleration(self, omega, torque):
        """ω̇ = (T − b ω)/J [rad/s²]."""
        return (torque - self.damping * omega) / self.inertia
