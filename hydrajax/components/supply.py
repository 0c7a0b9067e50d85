"""Hydraulic supply: constant supply and return pressures."""

import equinox as eqx
import numpy as np
from jaxtyping import ArrayLike

from .._checks import check, nonnegative


class Supply(eqx.Module):
    """Pump and tank lines held at constant pressure.

    Attributes:
        supply_pressure: P_S [Pa].
        return_pressure: P_R [Pa], with 0 <= P_R < P_S.
    """

    supply_pressure: ArrayLike
    return_pressure: ArrayLike = 0.0

    def __check_init__(self):
        nonnegative("Supply", "return_pressure", self.return_pressure, "Pa")
        check("Supply", "supply_pressure", self.supply_pressure, "Pa",
              lambda a: a > np.asarray(self.return_pressure, dtype=float),
              f"> return_pressure={self.return_pressure} Pa")

    @property
    def pressure_difference(self):
        """P_S − P_R [Pa]."""
        return self.supply_pressure - self.return_pressure
