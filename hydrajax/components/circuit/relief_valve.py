"""Direct-acting pressure-relief valve: linear pressure–flow characteristic above cracking."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check_fields
from .base import AbstractTwoPortElement


class ReliefValve(AbstractTwoPortElement):
    """Relieves the inlet node to the outlet (tank) above the cracking pressure:

        Q_ss = G · max(P_in − P_out − p_c, 0)

    the static pressure-override characteristic of a relief valve, linear with
    gradient G = ∂Q/∂P above cracking (Merritt, *Hydraulic Control Systems*,
    1967; the "pressure–flow gradient" of catalogue data). So a pump delivering
    Q into a node relieved this way settles at P = P_out + p_c + Q/G.

    With ``time_constant`` τ > 0 the poppet's motion is a first-order lag: the
    valve has a state Q_r (its flow) with τ dQ_r/dt = Q_ss − Q_r. With
    ``time_constant=None`` (the default) the valve is quasi-static, Q = Q_ss.

    Attributes:
        ports: the nodes at (inlet, outlet).
        cracking_pressure: p_c [Pa] (> 0).
        flow_gradient: G [m³/(s·Pa)] (> 0).
        time_constant: τ [s] (> 0), or None (quasi-static; the structure is static).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    cracking_pressure: ArrayLike
    flow_gradient: ArrayLike
    time_constant: ArrayLike | None = None

    port_roles: ClassVar[tuple[str, ...]] = ("inlet", "outlet")
    units: ClassVar[dict] = {"cracking_pressure": "Pa", "flow_gradient": "m^3/(s Pa)",
                             "time_constant": "s"}

    def __check_init__(self):
        lag = ("time_constant",) if self.time_constant is not None else ()
        check_fields(self, positive=("cracking_pressure", "flow_gradient") + lag)

    @property
    def internal_state_names(self):
        return ("Q_r",) if self.time_constant is not None else ()

    @property
    def internal_state_units(self):
        return ("m^3/s",) if self.time_constant is not None else ()

    def initial_internal_state(self, pressures):
        return jnp.zeros((1 if self.time_constant is not None else 0,))

    def internal_scale(self, pressure_scale):
        # the flow at 10 % pressure override
        scale = 0.1 * self.flow_gradient * pressure_scale
        return jnp.reshape(scale, (1,)) if self.time_constant is not None else jnp.zeros((0,))

    def static_flow(self, pressures):
        """Q_ss [m³/s]."""
        return self.flow_gradient * jnp.maximum(
            pressures[0] - pressures[1] - self.cracking_pressure, 0.0)

    def flow(self, pressures, z):
        return self.static_flow(pressures) if self.time_constant is None else z[0]

    def internal_rates(self, t, pressures, z):
        if self.time_constant is None:
            return z
        return jnp.reshape((self.static_flow(pressures) - z[0]) / self.time_constant, (1,))
