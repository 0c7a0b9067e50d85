"""Abstract valve: four metering lands feeding the two cylinder chambers.

Both valve families of the thesis (the unified proportional valve, Ch. 2–3, and
the servovalve with internal leakage, Ch. 4) have the same structure: chamber i
(i = 1, 2) is fed through a supply-side land and drained through a return-side
land,

    q_i = K_iS · φ(P_S − P_i) · a_iS(d_i x) − K_iR · φ(P_i − P_R) · a_iR(−d_i x),

with d = (+1, −1) (a positive spool position opens supply to chamber 1 and
chamber 2 to return), φ(Δp) = sgn(Δp)|Δp|^½ and a(·) the land's open length.
In the thesis's port notation Q_1 = q_1 and Q_2 = −q_2 (eqs. 2.4, 2.5, 4.2).
Lands are stored as stacked arrays of shape (2,) — index 0 is chamber 1 — so no
per-chamber code is written twice.
"""

import abc

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from ..orifice import orifice_pressure_factor
from ..supply import Supply

#: Direction of each chamber's supply opening for positive spool travel (a NumPy
#: constant: importing the package must not start JAX's backends).
CHAMBER_DIRECTION = np.array([1.0, -1.0])


class AbstractValve(eqx.Module):
    """A four-land valve. Subclasses give land coefficients and open lengths."""

    @abc.abstractmethod
    def land_coefficients(self):
        """(K_S, K_R): per-chamber flow coefficients, each shape (2,)."""

    @abc.abstractmethod
    def land_openings(self, x):
        """(a_S, a_R): open lengths of the supply and return lands, each shape (2,).

        ``x`` is the spool position (or, for a servovalve identified from
        current, the input current)."""

    #: Laminar-transition pressure of the orifice law [Pa] (0 = pure square-root law).
    transition_pressure: eqx.AbstractVar[ArrayLike]

    def land_flows(self, x, pressures, supply: Supply):
        """(Q_S, Q_R): flows through the supply and return lands of each chamber [m³/s].

        Q_S[i] flows from the supply into chamber i, Q_R[i] from chamber i to return
        (negative values are flow reversal)."""
        return self.land_flows_between(x, pressures, supply.supply_pressure,
                                       supply.return_pressure)

    def land_flows_between(self, x, pressures, supply_pressure, return_pressure):
        """:meth:`land_flows` with the pressures at the valve's P and T ports given
        directly [Pa] (in a circuit they are node pressures, not constants)."""
        k_s, k_r = self.land_coefficients()
        a_s, a_r = self.land_openings(x)
        pt = self.transition_pressure
        q_s = k_s * orifice_pressure_factor(supply_pressure - pressures, pt) * a_s
        q_r = k_r * orifice_pressure_factor(pressures - return_pressure, pt) * a_r
        return q_s, q_r

    def chamber_inflows(self, x, pressures, supply: Supply):
        """Net flow into chambers 1 and 2 [m³/s], shape (2,)."""
        q_s, q_r = self.land_flows(x, pressures, supply)
        return q_s - q_r

    def port_flows(self, x, pressures, supply: Supply):
        """(Q_1, Q_2) in the thesis's sign convention (eqs. 2.4–2.5, 4.2) [m³/s]."""
        q = self.chamber_inflows(x, pressures, supply)
        return q[0], -q[1]

    def supply_and_return_flows(self, x, pressures, supply: Supply):
        """(Q_S, Q_R): total flow drawn from supply and sent to return, eq. (4.3) [m³/s]."""
        q_s, q_r = self.land_flows(x, pressures, supply)
        return jnp.sum(q_s), jnp.sum(q_r)
