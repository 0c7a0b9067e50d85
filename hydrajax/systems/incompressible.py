"""Incompressible reduced system under Assumptions 1–4 of Section 2.4 (eqs. 2.12, 3.3)."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._checks import check
from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.controllers.base import AbstractController
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.saturation import saturation
from ..components.valves.piecewise_linear import PiecewiseLinearValve
from .._monotone_root import decreasing_root
from .base import AbstractSystem
from .valve_cylinder import VELOCITY_SCALE_RATE

#: Load-pressure root tolerance, relative to P_S − P_R.
LOAD_PRESSURE_RTOL = 1e-13


class IncompressibleSystem(AbstractSystem):
    """The model the simplified valve (3.3) was derived under: states (x_p, ẋ_p).

    With β → ∞ and equal areas A, Q_1 = Q_2 = A ẋ_p + R_ip P_L, and with the
    valve law (2.12) the load pressure solves, at each instant,

        m_1(P_L) u(x_v, ε_1, L) − m_2(P_L) u(−x_v, ε_2, L) = A ẋ_p + R_ip P_L,

    a strictly decreasing function of P_L on [−(P_S−P_R), P_S−P_R] (safeguarded
    Newton, implicit derivatives). Then m ẍ_p = A P_L − F_f(ẋ_p) − b ẋ_p − k x_p and
    P_1, P_2 = (P_S + P_R ± P_L)/2. Where no root exists in that range (a
    deadzone with the piston still moving), P_L saturates at ±(P_S − P_R).

    The cylinder's bulk modulus and volumes are not used; its areas must be
    equal (Assumption 1).

    Attributes:
        valve: the piecewise-linear valve (a matched spool, Assumption 3).
        cylinder, load, supply, controller: as in :class:`ValveCylinderSystem`.
        initial_position [m], initial_velocity [m/s].
    """

    valve: PiecewiseLinearValve
    cylinder: DoubleActingCylinder
    load: MassSpringDamper
    supply: Supply
    controller: AbstractController
    initial_position: ArrayLike = 0.0
    initial_velocity: ArrayLike = 0.0

    state_names: ClassVar[tuple[str, ...]] = ("x_p", "v_p")
    state_units: ClassVar[tuple[str, ...]] = ("m", "m/s")
    output_units: ClassVar[dict] = {"x_v": "m", "Q_1": "m^3/s", "Q_2": "m^3/s",
                                    "Q_L": "m^3/s", "P_L": "Pa", "P_1": "Pa", "P_2": "Pa",
                                    "F": "N"}

    def __check_init__(self):
        areas = self.cylinder.areas
        check("IncompressibleSystem", "cylinder.areas", areas, "m^2",
              lambda a: np.isclose(a[..., 0], a[..., 1], rtol=1e-12),
              "equal (A_1 = A_2, Assumption 1 of Section 2.4)")
        stroke = self.cylinder.stroke
        check("IncompressibleSystem", "initial_position", self.initial_position, "m",
              lambda a: np.abs(a) <= np.asarray(stroke) / 2,
              f"inside the stroke, |x_p| <= S/2 (S = {stroke} m)")

    @property
    def area(self):
        return self.cylinder.areas[..., 0]

    def initial_state(self):
        return jnp.stack([jnp.asarray(self.initial_position, float),
                          jnp.asarray(self.initial_velocity, float)])

    def load_pressure(self, t, y):
        """P_L [Pa] solving the algebraic flow balance at (t, y)."""
        xv = self.controller.spool_position(t, y, self)
        v = y[1]
        dp = self.supply.pressure_difference
        leak = self.cylinder.leakage_coefficient

        def balance(p):
            return self.valve.load_flow(xv, p, self.supply) - self.area * v - leak * p

        guess = self._one_land_load_pressure(xv, v)
        return decreasing_root(balance, -dp, dp, LOAD_PRESSURE_RTOL * dp, guess=guess)

    def _one_land_load_pressure(self, xv, v):
        """Closed-form P_L when at most one land is open (Newton's starting point).

        Supply land only (u_2 = 0): α u_1 √((Δ − P)/2) = A v + R P; with
        s = √((Δ − P)/2), 2R s² + α u_1 s − (A v + R Δ) = 0, so
        s = 2c/(b + √(b² + 8Rc)), b = α u_1, c = A v + R Δ. Return land only
        (u_1 = 0): with r = √((Δ + P)/2), 2R r² + α u_2 r − (R Δ − A v) = 0. No land
        open: P = −A v / R. In the underlap region, where both lands are open, the
        guess is the supply-land value and Newton finishes the job. Out-of-range
        values are clipped by the root finder."""
        valve, dp = self.valve, self.supply.pressure_difference
        leak, av = self.cylinder.leakage_coefficient, self.area * v
        u1 = saturation(xv, valve.lap_1, valve.spool_stroke)
        u2 = saturation(-xv, valve.lap_2, valve.spool_stroke)

        def positive_root(b, c):
            # root of 2R z² + b z − c = 0 with z >= 0 (c <= 0 → no positive root: 0)
            c = jnp.maximum(c, 0.0)
            disc = jnp.sqrt(b * b + 8.0 * leak * c)
            denominator = b + disc
            safe = denominator > 0
            return jnp.where(safe, 2.0 * c / jnp.where(safe, denominator, 1.0), 0.0)

        s = positive_root(valve.flow_coefficient * u1, av + leak * dp)
        r = positive_root(valve.flow_coefficient * u2, leak * dp - av)
        supply_only = dp - 2.0 * s * s
        return_only = 2.0 * r * r - dp
        leak_safe = jnp.where(leak > 0, leak, 1.0)
        closed = jnp.where(leak > 0, -av / leak_safe, -jnp.sign(av) * dp)
        return jnp.where(u1 > 0, supply_only, jnp.where(u2 > 0, return_only, closed))

    def vector_field(self, t, y):
        x, v = y[0], y[1]
        force = self.area * self.load_pressure(t, y) - self.cylinder.friction_force(v)
        return jnp.stack([v, self.load.acceleration(x, v, force)])

    def state_scale(self):
        half = self.cylinder.stroke / 2
        return jnp.stack([half, half * VELOCITY_SCALE_RATE])

    def outputs(self, t, y):
        p_l = self.load_pressure(t, y)
        q = self.area * y[1] + self.cylinder.leakage_coefficient * p_l
        mid = self.supply.supply_pressure + self.supply.return_pressure
        return {
            "x_v": self.controller.spool_position(t, y, self),
            "Q_1": q, "Q_2": q, "Q_L": q, "P_L": p_l,
            "P_1": (mid + p_l) / 2, "P_2": (mid - p_l) / 2,
            "F": self.area * p_l - self.cylinder.friction_force(y[1]),
        }

    def out_of_stroke(self, y):
        """|x_p| > S/2; never true for a constant-volume cylinder (no end stops, eqs. 3.5–3.6)."""
        if self.cylinder.constant_volume:
            return jnp.zeros((), bool)
        return jnp.abs(y[0]) > self.cylinder.stroke / 2

    def pressure_out_of_range(self, y, margin):
        return jnp.zeros((), bool)  # P_1, P_2 lie in [P_R, P_S] by construction
