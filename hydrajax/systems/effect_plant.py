"""Valve–cylinder–load plant carrying the candidate effects of the diagnosis library.

One system holds the baseline (critically centred valve, Q = α φ(ΔP) x per
land, saturated at ±L; cylinder with constant β; mass–spring–damper load) and
every candidate effect as a parameter whose "off" value reduces it exactly to
the baseline:

* lap ε [m] (valve_lap): every land opens as u(±x_v, ε, L), eq. (2.3)
  (ε > 0 underlap, ε < 0 overlap); off ε = 0;
* leakage opening x_0 [m] with gain k (valve_leakage): each land gains the
  Chapter 4 leakage opening x_0²/(x_0 + k·max(−z, 0)) (= x_0 when the land is
  open, → x_0²/(k|z|) when it is covered), so that for |x_v| < L the opening is
  eqs. (4.4)–(4.5); off x_0 = 0;
* cross-port leakage R_ip and smoothed Coulomb friction μ tanh(ẋ/v_s) of the
  cylinder (cylinder_leakage, coulomb_friction); off 0;
* entrained air X [-] (entrained_air): 1/β_eff = 1/β + X/max(P_i, P_floor);
  off X = 0;
* spool time constant τ [s] (spool_dynamics): with ``spool_lag=True`` the
  flow sees the actual spool x_s, τ ẋ_s = x_cmd − x_s, x_s(0) = x_cmd(0): for
  a cubic-spline command (all data-driven fits) its exact response
  :class:`~hydrajax.components.inputs.LaggedSpline`, computed once per solve
  in :meth:`EffectPlant.prepared` (no stiffness for τ small against the
  step); for any other command the fifth state x_s, integrated. With
  ``spool_lag=False`` the flow sees x_cmd − τ ẋ_cmd, the first-order
  expansion of the lag in τ (the same derivative at τ = 0, and exactly the
  baseline at τ = 0). The fifth state is constant unless it is integrated.

States y = (x_p [m], ẋ_p [m/s], P_1 [Pa], P_2 [Pa], x_s [m]).
"""

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike

from .._checks import check, nonnegative, positive
from ..components.actuators.cylinder import DoubleActingCylinder
from ..components.inputs.base import AbstractSignal
from ..components.inputs.cubic_spline import CubicSplineSignal
from ..components.inputs.lagged_spline import LaggedSpline
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.orifice import orifice_pressure_factor
from ..components.saturation import saturation
from ..components.supply import Supply
from ..components.valves.base import CHAMBER_DIRECTION
from .base import AbstractSystem
from .valve_cylinder import VELOCITY_SCALE_RATE


def leakage_opening(z, null_opening, leakage_gain):
    """Chapter 4 leakage opening x_0²/(x_0 + k·max(−z, 0)) [m]; 0 when x_0 = 0.

    Written so that value and derivatives stay finite at x_0 = 0 (the "off" value)."""
    cover = jnp.maximum(-z, 0.0)
    den = null_opening + leakage_gain * cover
    ok = den > 0
    safe = jnp.where(ok, den, 1.0)
    return jnp.where(ok, null_opening * null_opening / safe, null_opening)


class EffectPlant(AbstractSystem):
    """Baseline plant plus the diagnosis library's candidate effects (module doc).

    Attributes:
        flow_coefficient: α [m²/(s·Pa^½)] (Q = α φ(ΔP) x_v per land).
        spool_stroke: L [m], saturation at ±L.
        lap: ε [m], every land (|ε| < L); 0 = critically centred.
        null_opening: x_0 [m] (>= 0), Chapter 4 leakage opening; 0 = no leakage.
        leakage_gain: k [-] (>= 0), overlap resistance growth of the leakage.
        cylinder: areas, volumes, stroke, β, R_ip, μ, v_s, viscous friction.
        load: mass, damping b, stiffness k.
        supply: P_S, P_R [Pa].
        command: the command signal u(t): the commanded spool position [m], or the
            valve current [A] (then ``command_gain`` is in m/A).
        command_gain: K [m per unit of u], x_cmd = K u(t); 1 for a spool-position
            command.
        air_content: X [-] (>= 0), entrained air; 1/β_eff = 1/β + X/P.
        air_pressure_floor: P_floor [Pa] (> 0), pressure below which the air term
            is frozen (keeps β_eff finite near P = 0).
        spool_time_constant: τ [s] (>= 0).
        spool_lag: the flow sees the lagged spool (static; see module doc).
        spool_motion: x_s(t) of the lag, set by :meth:`prepared` (not a
            parameter; ``None`` until then).
        initial_position: x_p(0) [m]; initial_velocity: ẋ_p(0) [m/s];
        initial_pressures: (P_1(0), P_2(0)) [Pa].
        segment_states: (x_p [m], ẋ_p [m/s], P_1 [Pa], P_2 [Pa]) at the starts of the
            later segments of a record fitted by multiple shooting, shape (K − 1, 4)
            (:mod:`hydrajax.workflows.diagnosis.records`); ``None`` when unused. The
            vector field never reads it.
    """

    flow_coefficient: ArrayLike
    spool_stroke: ArrayLike
    lap: ArrayLike
    null_opening: ArrayLike
    leakage_gain: ArrayLike
    cylinder: DoubleActingCylinder
    load: MassSpringDamper
    supply: Supply
    command: AbstractSignal
    command_gain: ArrayLike = 1.0
    air_content: ArrayLike = 0.0
    air_pressure_floor: ArrayLike = 1e5
    spool_time_constant: ArrayLike = 0.0
    spool_lag: bool = eqx.field(static=True, default=False)
    initial_position: ArrayLike = 0.0
    initial_velocity: ArrayLike = 0.0
    initial_pressures: ArrayLike = (0.0, 0.0)
    spool_motion: AbstractSignal | None = None
    segment_states: ArrayLike | None = None

    state_names: ClassVar[tuple[str, ...]] = ("x_p", "v_p", "P_1", "P_2", "x_s")
    state_units: ClassVar[tuple[str, ...]] = ("m", "m/s", "Pa", "Pa", "m")
    output_units: ClassVar[dict] = {"x_v": "m", "P_L": "Pa", "Q_L": "m^3/s", "Q_1": "m^3/s",
                                    "F": "N"}
    units: ClassVar[dict] = {"flow_coefficient": "m^2/(s Pa^0.5)", "spool_stroke": "m",
                             "lap": "m", "null_opening": "m", "leakage_gain": "1",
                             "air_content": "1", "air_pressure_floor": "Pa",
                             "spool_time_constant": "s", "initial_position": "m",
                             "initial_velocity": "m/s", "initial_pressures": "Pa"}

    def __check_init__(self):
        n = "EffectPlant"
        positive(n, "flow_coefficient", self.flow_coefficient, self.units["flow_coefficient"])
        positive(n, "spool_stroke", self.spool_stroke, "m")
        positive(n, "command_gain", self.command_gain, "m per unit of the command")
        check(n, "lap", self.lap, "m", lambda a: np.abs(a) < np.asarray(self.spool_stroke),
              f"of magnitude < spool_stroke = {self.spool_stroke} m")
        nonnegative(n, "null_opening", self.null_opening, "m")
        nonnegative(n, "leakage_gain", self.leakage_gain, "1")
        nonnegative(n, "air_content", self.air_content, "1")
        positive(n, "air_pressure_floor", self.air_pressure_floor, "Pa")
        nonnegative(n, "spool_time_constant", self.spool_time_constant, "s")
        if self.spool_lag:
            positive(n, "spool_time_constant", self.spool_time_constant, "s")
        stroke = self.cylinder.stroke
        check(n, "initial_position", self.initial_position, "m",
              lambda a: np.abs(a) <= np.asarray(stroke) / 2,
              f"inside the stroke, |x_p| <= S/2 (S = {stroke} m)")

    # --- valve -------------------------------------------------------------------
    def land_openings(self, xv):
        d = CHAMBER_DIRECTION * xv
        lk = lambda z: leakage_opening(z, self.null_opening, self.leakage_gain)  # noqa: E731
        a_s = saturation(d, self.lap, self.spool_stroke) + lk(d)
        a_r = saturation(-d, self.lap, self.spool_stroke) + lk(-d)
        return a_s, a_r

    def chamber_inflows(self, xv, p):
        a_s, a_r = self.land_openings(xv)
        pt = 0.0
        q_s = self.flow_coefficient * orifice_pressure_factor(self.supply.supply_pressure - p, pt) * a_s
        q_r = self.flow_coefficient * orifice_pressure_factor(p - self.supply.return_pressure, pt) * a_r
        return q_s - q_r

    def _integrates_lag(self):
        return self.spool_lag and self.spool_motion is None

    def prepared(self):
        """With ``spool_lag`` and a spline command: the exact lag response as ``spool_motion``."""
        if self.spool_lag and isinstance(self.command, CubicSplineSignal):
            motion = LaggedSpline.of(self.command, self.spool_time_constant)
            return eqx.tree_at(lambda p: p.spool_motion, self, motion, is_leaf=lambda x: x is None)
        return self

    def effective_spool(self, t, y):
        if self.spool_lag:  # the lag is linear: the lagged x_cmd is K times the lagged u
            return y[4] if self.spool_motion is None else self.command_gain * self.spool_motion(t)
        xc, dxc = jax.jvp(self.commanded_spool, (jnp.asarray(t, float),),
                          (jnp.ones_like(t, float),))
        return xc - self.spool_time_constant * dxc

    def commanded_spool(self, t):
        """x_cmd(t) = K u(t) [m]."""
        return self.command_gain * self.command(t)

    # --- system ------------------------------------------------------------------
    def initial_state(self):
        p0 = jnp.broadcast_to(jnp.asarray(self.initial_pressures, float), (2,))
        return jnp.concatenate([jnp.stack([jnp.asarray(self.initial_position, float),
                                           jnp.asarray(self.initial_velocity, float)]), p0,
                                jnp.reshape(jnp.asarray(self.commanded_spool(0.0), float),
                                            (1,))])

    def vector_field(self, t, y):
        x, v, p = y[0], y[1], y[2:4]
        xv = self.effective_spool(t, y)
        q = self.chamber_inflows(xv, p)
        cyl = self.cylinder
        leak = cyl.leakage_coefficient * (p[0] - p[1])
        net = q - CHAMBER_DIRECTION * (cyl.areas * v + leak)
        inv_beta = 1.0 / cyl.bulk_modulus + self.air_content / jnp.maximum(
            p, self.air_pressure_floor)
        dp = net / (inv_beta * cyl.chamber_volumes(x))
        a = self.load.acceleration(x, v, cyl.net_force(p, v))
        if self._integrates_lag():
            tau = jnp.where(self.spool_time_constant > 0, self.spool_time_constant, 1.0)
            dxs = (self.commanded_spool(t) - y[4]) / tau
        else:
            dxs = jnp.zeros(())
        return jnp.concatenate([jnp.stack([v, a]), dp, jnp.reshape(dxs, (1,))])

    def state_scale(self):
        ps = self.supply.supply_pressure
        half = self.cylinder.stroke / 2
        return jnp.stack([half, half * VELOCITY_SCALE_RATE, ps, ps,
                          jnp.asarray(self.spool_stroke, float)])

    def outputs(self, t, y):
        """Spool position x_v, load pressure P_L = P_1 − P_2, load flow Q_L = (Q_1 − Q_2)/2,
        the flow Q_1 [m³/s] from the valve's A port into chamber 1 (what a flow
        meter in that line reads; the cylinder's cross-port leakage is inside the
        cylinder, behind it) and the rod force F = F_hyd − F_f [N], eq. (2.9)
        (what a load cell between rod and load reads, the piston's mass counted
        in the load's)."""
        p = y[2:4]
        xv = self.effective_spool(t, y)
        q = self.chamber_inflows(xv, p)
        return {"x_v": xv, "P_L": p[0] - p[1], "Q_L": (q[0] - q[1]) / 2, "Q_1": q[0],
                "F": self.cylinder.net_force(p, y[1])}

    def out_of_stroke(self, y):
        return jnp.abs(y[0]) > self.cylinder.stroke / 2

    def pressure_out_of_range(self, y, margin):
        p = y[2:4]
        return jnp.any((p < self.supply.return_pressure - margin)
                       | (p > self.supply.supply_pressure + margin))
