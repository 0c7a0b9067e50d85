"""Double-acting cylinder with its load, as a circuit element (eqs. 2.6–2.9, 3.4)."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import ParameterError
from ..actuators.cylinder import DoubleActingCylinder
from ..inputs.base import AbstractSignal
from ..loads.mass_spring_damper import MassSpringDamper
from .base import AbstractElement, scalars

#: The velocity state is scaled by (S/2)·this rate [1/s] (as in ValveCylinderSystem).
VELOCITY_SCALE_RATE = 10.0


class CylinderActuator(AbstractElement):
    """A :class:`~hydrajax.components.DoubleActingCylinder` whose chambers are the
    nodes at ports A (cap side, chamber 1) and B (rod side, chamber 2), driving
    its load. States (x_p [m], v_p [m/s]):

        ẋ_p = v_p,   m v̇_p = F − b v_p − k x_p + F_ext(t)       (2.9), (5.12a)
        F = A_1 P_1 − A_2 P_2 − F_f(v_p)
        into chamber i: −d_i (A_i v_p + R_ip (P_1 − P_2))       (2.7)
        chamber volume V_i = V_i0 + d_i A_i x_p                 (2.8)

    The chambers' β is their nodes' fluid, so the cylinder is given with
    ``bulk_modulus=None``. ``external_force`` is a force signal along +x_p [N]
    (gravity on a vertical load: a constant −m g).

    Attributes:
        ports: the nodes of (chamber 1 (A), chamber 2 (B)).
        cylinder: geometry, leakage and friction (``bulk_modulus=None``).
        load: the mass–spring–damper load.
        external_force: F_ext(t) [N], or None.
        initial_position: x_p(t0) [m] from mid-stroke.
        initial_velocity: v_p(t0) [m/s].
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    cylinder: DoubleActingCylinder
    load: MassSpringDamper
    external_force: AbstractSignal | None = None
    initial_position: ArrayLike = 0.0
    initial_velocity: ArrayLike = 0.0

    port_roles: ClassVar[tuple[str, ...]] = ("A", "B")
    has_range: ClassVar[bool] = True
    internal_state_names = ("x_p", "v_p")
    internal_state_units = ("m", "m/s")
    units: ClassVar[dict] = {"initial_position": "m", "initial_velocity": "m/s"}

    def __check_init__(self):
        if self.cylinder.bulk_modulus is not None:
            raise ParameterError(
                f"CylinderActuator(cylinder.bulk_modulus={self.cylinder.bulk_modulus}): in a "
                "circuit the chambers' bulk modulus is their nodes' fluid; give the cylinder "
                "bulk_modulus=None and set Fluid(bulk_modulus=...) on the nodes")

    def initial_internal_state(self, pressures):
        return jnp.stack([jnp.asarray(self.initial_position, float),
                          jnp.asarray(self.initial_velocity, float)])

    def internal_scale(self, pressure_scale):
        half = self.cylinder.stroke / 2
        return jnp.stack([half, half * VELOCITY_SCALE_RATE])

    def force(self, t, pressures, v):
        f = self.cylinder.net_force(pressures, v)
        if self.external_force is not None:
            f = f + self.external_force(t)
        return f

    def rates(self, t, pressures, z):
        x, v = z[0], z[1]
        q = -self.cylinder.chamber_outflows(v, pressures)
        a = self.load.acceleration(x, v, self.force(t, pressures, v))
        return q, scalars(v, a)

    def port_volumes(self, z):
        return self.cylinder.chamber_volumes(z[0])

    def outputs(self, t, pressures, z):
        return {"x_p": z[0], "v_p": z[1], "F": self.cylinder.net_force(pressures, z[1]),
                "P_L": pressures[0] - pressures[1]}

    output_units: ClassVar[dict] = {"x_p": "m", "v_p": "m/s", "F": "N", "P_L": "Pa"}

    def out_of_range(self, z):
        """|x_p| > S/2 (never for a constant-volume cylinder, as in eq. 3.5)."""
        if self.cylinder.constant_volume:
            return jnp.zeros((), bool)
        return jnp.abs(z[0]) > self.cylinder.stroke / 2
