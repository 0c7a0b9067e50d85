"""Pressure-compensated variable-displacement pump with first-order displacement dynamics."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ._opening import pressure_opening
from .base import AbstractTwoPortElement


class CompensatedPump(AbstractTwoPortElement):
    """A variable pump whose compensator destrokes it as the outlet pressure
    approaches the setting p_set:

        ε_ss = 1 − clip((P_out − P_in − (p_set − Δp_r))/Δp_r, 0, 1)
        τ dε/dt = ε_ss − ε,   Q = ε·D_max·ω − C_l·(P_out − P_in)

    full stroke below p_set − Δp_r, zero stroke at p_set (the standard
    compensator characteristic; Merritt, *Hydraulic Control Systems*, 1967, on
    pressure-compensated pumps). ε ∈ [0, 1] is the displacement fraction, a state.

    Attributes:
        ports: the nodes at (inlet, outlet).
        max_displacement: D_max [m³/rad] (> 0).
        speed: ω [rad/s] (>= 0).
        compensator_pressure: p_set [Pa] (> 0), the pressure rise at zero stroke.
        regulation_range: Δp_r [Pa] (> 0).
        time_constant: τ [s] (> 0).
        leakage_coefficient: C_l [m³/(s·Pa)] (>= 0).
        initial_fraction: ε(t0) [-] in [0, 1].
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    max_displacement: ArrayLike
    speed: ArrayLike
    compensator_pressure: ArrayLike
    regulation_range: ArrayLike
    time_constant: ArrayLike
    leakage_coefficient: ArrayLike = 0.0
    initial_fraction: ArrayLike = 1.0

    port_roles: ClassVar[tuple[str, ...]] = ("inlet", "outlet")
    units: ClassVar[dict] = {"max_displacement": "m^3/rad", "speed": "rad/s",
                             "compensator_pressure": "Pa", "regulation_range": "Pa",
                             "time_constant": "s", "leakage_coefficient": "m^3/(s Pa)",
                             "initial_fraction": "1"}

    def __check_init__(self):
        check_fields(self, positive=("max_displacement", "compensator_pressure",
                                     "regulation_range", "time_constant"),
                     nonnegative=("speed", "leakage_coefficient", "initial_fraction"))

    internal_state_names = ("epsilon",)
    internal_state_units = ("1",)

    def initial_internal_state(self, pressures):
        return jnp.reshape(jnp.asarray(self.initial_fraction, float), (1,))

    def internal_scale(self, pressure_scale):
        return jnp.ones((1,))

    def steady_fraction(self, pressures):
        rise = pressures[1] - pressures[0]
        return 1.0 - pressure_opening(rise - (self.compensator_pressure - self.regulation_range),
                                      self.regulation_range)

    def flow(self, pressures, z):
        return (z[0] * self.max_displacement * self.speed
                - self.leakage_coefficient * (pressures[1] - pressures[0]))

    def internal_rates(self, t, pressures, z):
        de = (self.steady_fraction(pressures) - z[0]) / self.time_constant
        return jnp.reshape(de, (1,))
