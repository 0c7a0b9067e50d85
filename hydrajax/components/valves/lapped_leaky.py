"""Symmetric spool valve with one lap on every land and the Chapter 4 leakage
opening around null (eqs. 2.3, 4.4–4.5): the valve of the diagnosis plant."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..._checks import check, check_fields
from ..saturation import saturation
from .base import CHAMBER_DIRECTION, AbstractValve


def leakage_opening(z, null_opening, leakage_gain):
    """Chapter 4 leakage opening x_0²/(x_0 + k·max(−z, 0)) [m]; 0 when x_0 = 0.

    Written so that value and derivatives stay finite at x_0 = 0 (the "off" value)."""
    cover = jnp.maximum(-z, 0.0)
    den = null_opening + leakage_gain * cover
    ok = den > 0
    safe = jnp.where(ok, den, 1.0)
    return jnp.where(ok, null_opening * null_opening / safe, null_opening)


class LappedLeakyValve(AbstractValve):
    """A matched symmetric spool: every land has the lap ε and leaks around null.

    For chamber i with d = (+1, −1), the supply land opens as a(d_i x) and
    the return land as a(−d_i x), with

        a(z) = u(z, ε, L) + x_0² / (x_0 + k·max(−z, 0))

    and Q = α φ(Δp) a per land. u is the saturation of eq. (2.3) (ε > 0
    underlap, ε < 0 overlap, open length capped at L); the second term is the
    Chapter 4 leakage opening: x_0 while the land is open, x_0²/(k|z|) → 0 as
    it is covered, so that for ε = 0 and |x| < L the opening is eqs.
    (4.4)–(4.5). With x_0 = 0 and ε = 0 it is the critically centred valve
    Q = α φ(Δp) x of the thesis's simplified analyses.

    Attributes:
        flow_coefficient: α [m²/(s·Pa^½)].
        spool_stroke: L [m] (> 0).
        lap: ε [m] of every land, |ε| < L.
        null_opening: x_0 [m] (>= 0); 0 = no leakage.
        leakage_gain: k [-] (>= 0), growth of the leakage resistance with overlap.
        transition_pressure: laminar-transition pressure [Pa]; 0 = turbulent law.
    """

    flow_coefficient: ArrayLike
    spool_stroke: ArrayLike
    lap: ArrayLike = 0.0
    null_opening: ArrayLike = 0.0
    leakage_gain: ArrayLike = 0.0
    transition_pressure: ArrayLike = 0.0

    units: ClassVar[dict] = {"flow_coefficient": "m^2/(s Pa^0.5)", "spool_stroke": "m",
                             "lap": "m", "null_opening": "m", "leakage_gain": "1",
                             "transition_pressure": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient", "spool_stroke"),
                     nonnegative=("null_opening", "leakage_gain", "transition_pressure"))
        check("LappedLeakyValve", "lap", self.lap, "m",
              lambda a: np.abs(a) < np.asarray(self.spool_stroke),
              f"of magnitude < spool_stroke = {self.spool_stroke} m")

    def land_coefficients(self):
        k = jnp.full((2,), self.flow_coefficient)
        return k, k

    def land_openings(self, x):
        d = CHAMBER_DIRECTION * x
        a_s = (saturation(d, self.lap, self.spool_stroke)
               + leakage_opening(d, self.null_opening, self.leakage_gain))
        a_r = (saturation(-d, self.lap, self.spool_stroke)
               + leakage_opening(-d, self.null_opening, self.leakage_gain))
        return a_s, a_r
