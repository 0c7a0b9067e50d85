"""Unified proportional valve with per-land lapping (thesis eqs. 2.1–2.5, 3.2)."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from ..saturation import saturation
from .base import CHAMBER_DIRECTION, AbstractValve


class UnifiedProportionalValve(AbstractValve):
    """Spool valve whose four lands each have their own lap ε (eqs. 2.1–2.5).

    Q_1 = α[φ(P_S−P_1) u(x_v, ε_1S, L) − φ(P_1−P_R) u(−x_v, ε_1R, L)]   (2.4)
    Q_2 = α[φ(P_2−P_R) u(x_v, ε_2R, L) − φ(P_S−P_2) u(−x_v, ε_2S, L)]   (2.5)

    Critical-centre (all ε = 0), overlapped (ε < 0), underlapped (ε > 0),
    asymmetric (ε_1S ≠ ε_1R) and offset spools are all parameter values.

    Attributes:
        flow_coefficient: α = C_d w √(2/ρ) [m^2.5/kg^0.5] (equivalently m²/(s·Pa^½)).
        spool_stroke: L, spool travel at which a port is fully open [m].
        supply_laps: (ε_1S, ε_2S), laps of the supply-side lands of ports 1, 2 [m].
        return_laps: (ε_1R, ε_2R), laps of the return-side lands [m].
        transition_pressure: laminar-transition pressure of the orifice law [Pa];
            0 (default) is the thesis's turbulent law exactly.
    """

    flow_coefficient: ArrayLike
    spool_stroke: ArrayLike
    supply_laps: ArrayLike = eqx.field(converter=jnp.asarray)
    return_laps: ArrayLike = eqx.field(converter=jnp.asarray)
    transition_pressure: ArrayLike = 0.0

    units: ClassVar[dict] = {
        "flow_coefficient": "m^2.5/kg^0.5",
        "spool_stroke": "m",
        "supply_laps": "m",
        "return_laps": "m",
        "transition_pressure": "Pa",
    }

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient", "spool_stroke"),
                     nonnegative=("transition_pressure",), pairs=("supply_laps", "return_laps"))
        name = "UnifiedProportionalValve"
        for field in ("supply_laps", "return_laps"):
            check(name, field, getattr(self, field), "m",
                  lambda a: np.abs(a) < np.asarray(self.spool_stroke)[..., None],
                  f"of magnitude < spool_stroke = {self.spool_stroke} m")

    @classmethod
    def symmetric(cls, flow_coefficient, spool_stroke, lap=0.0, transition_pressure=0.0):
        """Matched symmetric spool: all four lands have lap ``lap`` [m]."""
        laps = jnp.stack([jnp.asarray(lap, float)] * 2, axis=-1)
        return cls(flow_coefficient, spool_stroke, laps, laps, transition_pressure)

    @classmethod
    def matched(cls, flow_coefficient, spool_stroke, lap_1, lap_2, transition_pressure=0.0):
        """Matched spool of Assumption 3 (Section 2.4): ε_1 = ε_1S = ε_2R, ε_2 = ε_1R = ε_2S."""
        supply = jnp.stack([jnp.asarray(lap_1, float), jnp.asarray(lap_2, float)], axis=-1)
        ret = jnp.stack([jnp.asarray(lap_2, float), jnp.asarray(lap_1, float)], axis=-1)
        return cls(flow_coefficient, spool_stroke, supply, ret, transition_pressure)

    def land_coefficients(self):
        k = jnp.full((2,), self.flow_coefficient)
        return k, k

    def land_openings(self, x):
        d = CHAMBER_DIRECTION * x
        a_s = saturation(d, self.supply_laps, self.spool_stroke)
        a_r = saturation(-d, self.return_laps, self.spool_stroke)
        return a_s, a_r
