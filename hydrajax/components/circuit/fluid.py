"""Hydraulic fluid of a circuit node: bulk modulus law, density, vapour pressure."""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields


class Fluid(eqx.Module):
    """The fluid in a node, with an optional entrained-air fraction.

        1/β_eff(P) = 1/β + X_air / max(P, P_floor)

    is the law of the diagnosis library's ``entrained_air`` effect: the free air
    (volume fraction X_air at pressure P, isothermal) adds its compressibility
    1/P to the liquid's 1/β. P_floor keeps the law finite near zero gauge
    pressure. With X_air = 0 (the default) β_eff = β, the constant bulk
    modulus of the thesis (eq. 2.7).

    Pressures in a circuit are gauge pressures, as in the thesis (the tank is
    P_R = 0). A node never falls below ``vapour_pressure``: at that floor the
    liquid column breaks (cavitation), the node's pressure stops falling and the
    circuit reports the node as cavitating.

    Attributes:
        bulk_modulus: β [Pa] (> 0).
        density: ρ [kg/m³] (> 0); used by lines (fluid inertia).
        air_content: X_air [-] (>= 0).
        air_pressure_floor: P_floor [Pa] (> 0).
        vapour_pressure: the cavitation floor [Pa, gauge]; default −1.0e5 Pa,
            about zero absolute pressure; −inf for none.
    """

    bulk_modulus: ArrayLike
    density: ArrayLike = 870.0
    air_content: ArrayLike = 0.0
    air_pressure_floor: ArrayLike = 1.0e5
    vapour_pressure: ArrayLike = -1.0e5

    units: ClassVar[dict] = {"bulk_modulus": "Pa", "density": "kg/m^3", "air_content": "1",
                             "air_pressure_floor": "Pa", "vapour_pressure": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("bulk_modulus", "density", "air_pressure_floor"),
                     nonnegative=("air_content",))
        if self.has_floor:
            check("Fluid", "vapour_pressure", self.vapour_pressure, "Pa",
                  lambda a: a < np.asarray(self.air_pressure_floor, float),
                  f"< air_pressure_floor = {self.air_pressure_floor} Pa, or -inf for no floor")

    @property
    def has_floor(self) -> bool:
        """False for ``vapour_pressure = -inf`` given as a value (no cavitation
        floor: the thesis's chambers); the right-hand side then carries no
        cavitation test at all. A traced value (a sweep's or a fit's input) keeps
        the test: with −inf it never acts."""
        v = self.vapour_pressure
        if isinstance(v, jax.core.Tracer):
            return True
        return not bool(np.all(np.asarray(v, float) == -np.inf))

    @property
    def entrains_air(self) -> bool:
        """False for ``air_content`` given as the number 0 (not an array a sweep,
        a fit or a stack could change): β_eff is then β and none of the air law
        is computed."""
        return not (isinstance(self.air_content, float) and self.air_content == 0.0)

    def effective_bulk_modulus(self, pressure):
        """β_eff(P) [Pa], written β/(1 + β X_air/max(P, P_floor)) so that it is β
        exactly when X_air = 0."""
        if not self.entrains_air:
            return self.bulk_modulus
        return self.bulk_modulus / (1.0 + self.bulk_modulus * self.air_content
                                    / jnp.maximum(pressure, self.air_pressure_floor))

    @property
    def wave_speed(self):
        """c = √(β/ρ) [m/s], the speed of sound in the liquid."""
        return jnp.sqrt(self.bulk_modulus / self.density)
