"""Double-acting hydraulic cylinder (thesis eqs. 2.6–2.9, 3.4–3.6, 5.1)."""

from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import ArrayLike

from ..._checks import _concrete, check, check_fields
from ..valves.base import CHAMBER_DIRECTION


class DoubleActingCylinder(eqx.Module):
    """Two compressible chambers with cross-port leakage and friction.

    The piston position x_p is measured from mid-stroke (|x_p| <= S/2), so that

        V_i = V_i0 + d_i A_i x_p,  d = (+1, −1)                  (2.8), (3.4)
        (V_i/β) Ṗ_i = q_i − d_i A_i ẋ_p − d_i R_ip (P_1 − P_2)   (2.7), (3.4), (5.1)
        F_hyd = A_1 P_1 − A_2 P_2,  F = F_hyd − F_f(ẋ_p)          (2.9)
        F_f = (μ + ΔF_s e^{−(ẋ_p/v_st)²}) s(ẋ_p) + b ẋ_p

    where q_i is the valve flow into chamber i and V_i0 the chamber volume at
    mid-stroke including lines and fittings. (The thesis's 2.8 measures x from
    the cap end: V_10 + A_1 x, V_20 + A_2 (S − x); that is the same model with
    x_thesis = x_p + S/2 and V_i0 = V_i0,thesis + A_i S/2.) With
    ``constant_volume=True`` the chamber volumes are frozen at V_i0 (eqs. 3.5–3.6);
    that idealisation has no end stops, so the kernel's out-of-stroke status is
    not raised for it (the stroke is still used for state scaling).

    s(v) is sgn(v) when ``friction_velocity`` is 0 and tanh(v/v_s) otherwise: a
    smooth Coulomb law that replaces the stick phase (|v| ≲ v_s) by a steep viscous
    slope μ/v_s. It removes the discontinuity that makes adaptive solvers stall
    at every velocity reversal, at the price of letting the piston creep under
    loads below μ. The optional Stribeck term (Armstrong-Hélouvry, Dupont and
    Canudas de Wit, *Automatica* 30, 1994) raises the friction to the
    breakaway level μ + ΔF_s at low speed and lets it fall towards μ above v_st.

    Attributes:
        areas: (A_1, A_2) piston areas [m²].
        volumes: (V_10, V_20) chamber volumes at mid-stroke [m³].
        stroke: S, total piston stroke [m]; ends at x_p = ±S/2.
        bulk_modulus: β [Pa]; ``None`` for a cylinder inside a circuit, where the
            fluid of the chamber nodes gives β (one source for it).
        leakage_coefficient: R_ip, cross-piston leakage [m³/(s·Pa)].
        coulomb_friction: μ [N].
        viscous_friction: b_f [N·s/m].
        friction_velocity: v_s, smoothing width of sgn [m/s] (0 = exact sgn).
        stribeck_friction: ΔF_s = F_breakaway − μ, the Stribeck peak above the
            Coulomb level [N] (0, the default: no Stribeck effect).
        stribeck_velocity: v_st, the Stribeck velocity [m/s] (> 0).
        constant_volume: freeze V_i at V_i0 (eq. 3.5) (static).
    """

    areas: ArrayLike = eqx.field(converter=jnp.asarray)
    volumes: ArrayLike = eqx.field(converter=jnp.asarray)
    stroke: ArrayLike
    bulk_modulus: ArrayLike | None = None
    leakage_coefficient: ArrayLike = 0.0
    coulomb_friction: ArrayLike = 0.0
    viscous_friction: ArrayLike = 0.0
    friction_velocity: ArrayLike = 0.0
    stribeck_friction: ArrayLike = 0.0
    stribeck_velocity: ArrayLike = 0.01
    constant_volume: bool = eqx.field(static=True, default=False)

    units: ClassVar[dict] = {
        "areas": "m^2", "volumes": "m^3", "stroke": "m", "bulk_modulus": "Pa",
        "leakage_coefficient": "m^3/(s Pa)", "coulomb_friction": "N",
        "viscous_friction": "N s/m", "friction_velocity": "m/s",
        "stribeck_friction": "N", "stribeck_velocity": "m/s",
    }

    def __check_init__(self):
        given_beta = ("bulk_modulus",) if self.bulk_modulus is not None else ()
        check_fields(self, positive=("areas", "volumes", "stroke", "stribeck_velocity")
                     + given_beta,
                     nonnegative=("leakage_coefficient", "coulomb_friction",
                                  "viscous_friction", "friction_velocity",
                                  "stribeck_friction"),
                     pairs=("areas", "volumes"), pair_order="(chamber 1, chamber 2)")
        name = "DoubleActingCylinder"
        areas, stroke = _concrete(self.areas), _concrete(self.stroke)
        if not self.constant_volume and areas is not None and stroke is not None:
            check(name, "volumes", self.volumes, "m^3",
                  lambda v: v - areas * stroke[..., None] / 2 > 0,
                  f"> areas·stroke/2 = {areas * stroke[..., None] / 2} m³ "
                  "(each chamber must keep a positive volume at the end of stroke)")

    @classmethod
    def symmetric(cls, area, total_volume, stroke, bulk_modulus, leakage_coefficient=0.0,
                  constant_volume=False, **friction):
        """Equal areas A and V_10 = V_20 = V_t/2 (Section 3.3)."""
        a = jnp.stack([jnp.asarray(area, float)] * 2, axis=-1)
        v = jnp.stack([jnp.asarray(total_volume, float) / 2] * 2, axis=-1)
        return cls(a, v, stroke, bulk_modulus, leakage_coefficient,
                   constant_volume=constant_volume, **friction)

    def chamber_volumes(self, x):
        """(V_1, V_2) [m³] at piston position x [m]."""
        if self.constant_volume:
            return self.volumes
        return self.volumes + CHAMBER_DIRECTION * self.areas * x

    def chamber_outflows(self, v, pressures):
        """Flow leaving each chamber's fluid other than through its port [m³/s]:
        the swept volume d_i A_i ẋ_p plus the cross-port leak d_i R_ip (P_1 − P_2),
        the terms of continuity (2.7) that belong to the cylinder."""
        leak = self.leakage_coefficient * (pressures[0] - pressures[1])
        return CHAMBER_DIRECTION * (self.areas * v + leak)

    def hydraulic_force(self, pressures):
        """F_hyd = A_1 P_1 − A_2 P_2 [N]."""
        return jnp.sum(CHAMBER_DIRECTION * self.areas * pressures)

    def friction_force(self, v):
        """F_f = (μ + ΔF_s e^{−(v/v_st)²}) s(v) + b_f v [N]."""
        vs = self.friction_velocity
        smooth = vs > 0
        vs_safe = jnp.where(smooth, vs, 1.0)
        sign = jnp.where(smooth, jnp.tanh(v / vs_safe), jnp.sign(v))
        level = self.coulomb_friction + self.stribeck_friction * jnp.exp(
            -(v / self.stribeck_velocity) ** 2)
        return level * sign + self.viscous_friction * v

    def net_force(self, pressures, v):
        """F = F_hyd − F_f, eq. (2.9) [N]."""
        return self.hydraulic_force(pressures) - self.friction_force(v)
