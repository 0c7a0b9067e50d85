"""Simplified piecewise-linear valve (thesis eqs. 2.12 and 3.3)."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from ..saturation import saturation
from ..supply import Supply


class PiecewiseLinearValve(eqx.Module):
    """Load flow of a matched spool under Assumptions 1–4 of Section 2.4.

    Q_1 = Q_2 = m_1 u(x_v, ε_1, L) − m_2 u(−x_v, ε_2, L)                (2.12)
    m_1 = α √((P_S − P_R − P_L)/2),  m_2 = α √((P_S − P_R + P_L)/2)

    With ε_1 = ε_2 = ε this is eq. (3.3). The slopes are real only for
    |P_L| <= P_S − P_R (Assumption 4); outside that range the radicand is taken
    as 0 (the flow through a land with no pressure drop).

    Attributes:
        flow_coefficient: α [m^2.5/kg^0.5].
        spool_stroke: L [m].
        lap_1: ε_1 = ε_1S = ε_2R [m] (positive = underlap).
        lap_2: ε_2 = ε_1R = ε_2S [m].
    """

    flow_coefficient: ArrayLike
    spool_stroke: ArrayLike
    lap_1: ArrayLike = 0.0
    lap_2: ArrayLike = 0.0

    units: ClassVar[dict] = {"flow_coefficient": "m^2.5/kg^0.5", "spool_stroke": "m",
                             "lap_1": "m", "lap_2": "m"}

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient", "spool_stroke"))
        name = "PiecewiseLinearValve"
        for field in ("lap_1", "lap_2"):
            check(name, field, getattr(self, field), "m",
                  lambda a: np.abs(a) < np.asarray(self.spool_stroke),
                  f"of magnitude < spool_stroke = {self.spool_stroke} m")

    @classmethod
    def from_unified(cls, valve):
        """The simplified model of a matched :class:`UnifiedProportionalValve`.

        Raises ``ValueError`` if the valve is not matched (Assumption 3)."""
        supply, ret = np.asarray(valve.supply_laps), np.asarray(valve.return_laps)
        if not (np.allclose(supply[..., 0], ret[..., 1]) and np.allclose(supply[..., 1], ret[..., 0])):
            raise ValueError(
                "PiecewiseLinearValve.from_unified: the valve is not matched "
                f"(need ε_1S = ε_2R and ε_1R = ε_2S; got supply_laps={supply}, "
                f"return_laps={ret}) — Assumption 3 of Section 2.4")
        return cls(valve.flow_coefficient, valve.spool_stroke,
                   valve.supply_laps[..., 0], valve.supply_laps[..., 1])

    def slopes(self, load_pressure, supply: Supply):
        """(m_1, m_2) of eq. (2.12) [m²/s]."""
        dp = supply.pressure_difference
        m1 = self.flow_coefficient * jnp.sqrt(jnp.maximum(dp - load_pressure, 0.0) / 2)
        m2 = self.flow_coefficient * jnp.sqrt(jnp.maximum(dp + load_pressure, 0.0) / 2)
        return m1, m2

    def load_flow(self, x, load_pressure, supply: Supply):
        """Q_1 = Q_2 = Q_L [m³/s] at spool position ``x`` [m] and load pressure [Pa]."""
        m1, m2 = self.slopes(load_pressure, supply)
        return (m1 * saturation(x, self.lap_1, self.spool_stroke)
                - m2 * saturation(-x, self.lap_2, self.spool_stroke))

    def flow_gain(self, load_pressure, supply: Supply):
        """K_q = m_1 + m_2 [m²/s], the slope in the underlap region (Section 2.4)."""
        m1, m2 = self.slopes(load_pressure, supply)
        return m1 + m2

    def flow_gain_bounds(self, supply: Supply):
        """(α√(P_S−P_R), √2 α√(P_S−P_R)): bounds on K_q for |P_L| <= P_S − P_R [m²/s]."""
        low = self.flow_coefficient * jnp.sqrt(supply.pressure_difference)
        return low, jnp.sqrt(2.0) * low
