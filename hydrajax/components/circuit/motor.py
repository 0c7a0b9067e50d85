"""Hydraulic motor with a rotary load."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..inputs.base import AbstractSignal
from ..loads.rotary_inertia import RotaryInertia
from .base import AbstractElement, scalars


class HydraulicMotor(AbstractElement):
    """A fixed-displacement motor between nodes A and B driving a rotary inertia
    (Merritt, *Hydraulic Control Systems*, 1967, on valve-controlled motors).
    States (θ [rad], ω [rad/s]):

        Q_m = D ω + C_l (P_A − P_B)         (flow out of A, into B)
        T = D (P_A − P_B) − T_c s(ω)        (D per radian: T = D_rev Δp/2π)
        J ω̇ = T − b ω − T_load(t)

    with s(ω) = tanh(ω/ω_s) (ω_s > 0) or sgn(ω), like the cylinder's Coulomb
    friction.

    Attributes:
        ports: the nodes at (A, B).
        displacement: D [m³/rad] (> 0).
        load: the rotary inertia.
        leakage_coefficient: C_l, cross-port leakage [m³/(s·Pa)] (>= 0).
        friction_torque: T_c, Coulomb friction [N·m] (>= 0).
        friction_speed: ω_s, smoothing width of sgn [rad/s] (>= 0).
        load_torque: T_load(t) [N·m] opposing +ω, or None.
        initial_speed: ω(t0) [rad/s].
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    displacement: ArrayLike
    load: RotaryInertia
    leakage_coefficient: ArrayLike = 0.0
    friction_torque: ArrayLike = 0.0
    friction_speed: ArrayLike = 0.0
    load_torque: AbstractSignal | None = None
    initial_speed: ArrayLike = 0.0

    port_roles: ClassVar[tuple[str, ...]] = ("A", "B")
    internal_state_names = ("theta", "omega")
    internal_state_units = ("rad", "rad/s")
    units: ClassVar[dict] = {"displacement": "m^3/rad", "leakage_coefficient": "m^3/(s Pa)",
                             "friction_torque": "N m", "friction_speed": "rad/s",
                             "initial_speed": "rad/s"}

    def __check_init__(self):
        check_fields(self, positive=("displacement",),
                     nonnegative=("leakage_coefficient", "friction_torque", "friction_speed"))

    def initial_internal_state(self, pressures):
        return jnp.stack([jnp.zeros(()), jnp.asarray(self.initial_speed, float)])

    def internal_scale(self, pressure_scale):
        # the no-load speed at which D ω equals the leakage at the rated pressure
        # is not known in general; use the angle and speed of one radian per second
        return jnp.ones((2,))

    def torque(self, pressures, omega):
        """T = D (P_A − P_B) − T_c s(ω) [N·m]."""
        ws = self.friction_speed
        smooth = ws > 0
        sign = jnp.where(smooth, jnp.tanh(omega / jnp.where(smooth, ws, 1.0)), jnp.sign(omega))
        return self.displacement * (pressures[0] - pressures[1]) - self.friction_torque * sign

    def rates(self, t, pressures, z):
        omega = z[1]
        qm = self.displacement * omega + self.leakage_coefficient * (pressures[0] - pressures[1])
        torque = self.torque(pressures, omega)
        if self.load_torque is not None:
            torque = torque - self.load_torque(t)
        return scalars(-qm, qm), scalars(omega, self.load.acceleration(omega, torque))

    def outputs(self, t, pressures, z):
        return {"omega": z[1], "T": self.torque(pressures, z[1])}

    output_units: ClassVar[dict] = {"omega": "rad/s", "T": "N m"}
