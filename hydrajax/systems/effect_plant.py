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
  ``spool_lag`` is an array, not part of a compiled program's structure: the
  plant with and without the lag shares one program (a diagnosis compiles its
  fit once for every candidate, the lag's refit included); a ``lax.cond`` on
  it evaluates the selected form alone (its values and derivatives, exactly).

The valve (:class:`~hydrajax.components.LappedLeakyValve`: lap and leakage
opening), the chambers' fluid (:class:`~hydrajax.components.circuit.Fluid`
with the entrained air) and the cylinder with its load are the circuit of
:func:`~hydrajax.systems.valve_cylinder_circuit`; this class adds the spool
lag, holds the effects' parameters where the library addresses them, and
keeps the thesis's state order.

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
from ..components.circuit import Fluid
from ..components.inputs.base import AbstractSignal
from ..components.inputs.constant import Constant
from ..components.inputs.cubic_spline import CubicSplineSignal
from ..components.inputs.lagged_spline import LaggedSpline
from ..components.loads.mass_spring_damper import MassSpringDamper
from ..components.supply import Supply
from ..components.valves.lapped_leaky import LappedLeakyValve
from .base import AbstractSystem
from .circuit import Circuit
from .valve_cylinder import swap_state_order, valve_cylinder_circuit


def _concrete_true(flag) -> bool:
    """``flag`` is known (not traced) and true."""
    return not isinstance(flag, jax.core.Tracer) and bool(np.any(np.asarray(flag)))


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
        spool_lag: the flow sees the lagged spool (a bool array, an input of compiled
            programs; see module doc).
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
    spool_lag: ArrayLike = eqx.field(default=False, converter=lambda v: jnp.asarray(v, bool))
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
        if _concrete_true(self.spool_lag):
            positive(n, "spool_time_constant", self.spool_time_constant, "s")
        stroke = self.cylinder.stroke
        check(n, "initial_position", self.initial_position, "m",
              lambda a: np.abs(a) <= np.asarray(stroke) / 2,
              f"inside the stroke, |x_p| <= S/2 (S = {stroke} m)")

    # --- the circuit ---------------------------------------------------------------
    def valve(self) -> LappedLeakyValve:
        """The plant's valve: lap ε and leakage opening x_0, k on every land."""
        return LappedLeakyValve(self.flow_coefficient, self.spool_stroke, self.lap,
                                self.null_opening, self.leakage_gain)

    def fluid(self) -> Fluid:
        """The chambers' fluid: the cylinder's β with the entrained air X; no
        cavitation floor (the status bounds the pressures instead)."""
        return Fluid(self.cylinder.bulk_modulus, air_content=self.air_content,
                     air_pressure_floor=self.air_pressure_floor, vapour_pressure=-np.inf)

    def circuit(self, spool_position=0.0) -> Circuit:
        """The plant without its spool lag as a circuit (a directional valve and a
        cylinder actuator between two chamber nodes), the spool held at
        ``spool_position`` [m]. States (P_1, P_2, x_p, ẋ_p)."""
        return valve_cylinder_circuit(self.valve(), self.cylinder, self.load, self.supply,
                                      Constant(spool_position), fluid=self.fluid())

    def _lag_time_constant(self):
        """τ where the lag is on, 1 s where it is off (the unselected form stays finite,
        and so do its derivatives)."""
        return jnp.where(self.spool_lag, self.spool_time_constant, 1.0)

    def prepared(self):
        """With a non-periodic spline command: the exact lag response as ``spool_motion``
        (used where ``spool_lag`` is on; any other command integrates the lag)."""
        if isinstance(self.command, CubicSplineSignal) and not self.command.periodic:
            motion = LaggedSpline.of(self.command, self._lag_time_constant())
            return eqx.tree_at(lambda p: p.spool_motion, self, motion, is_leaf=lambda x: x is None)
        return self

    def effective_spool(self, t, y):
        """The spool position the flow sees: the lagged spool where ``spool_lag`` is on
        (the lag is linear: the lagged x_cmd is K times the lagged u), else
        x_cmd − τ ẋ_cmd. A ``lax.cond`` picks the form: only the chosen one is
        evaluated (both under a ``vmap`` over the flag), and the spline look-up is
        done once per evaluation rather than in every fused consumer (a 4000-row
        record's RK4 solve at 8 steps per sample: 155–284 ms before, 84–92 ms;
        ``benchmarks/NOTES.md``)."""
        t = jnp.asarray(t, float)

        def expansion():
            xc, dxc = jax.jvp(self.commanded_spool, (t,), (jnp.ones_like(t),))
            return xc - self.spool_time_constant * dxc

        def lagged():
            if self.spool_motion is None:
                return y[4]
            return self.command_gain * self.spool_motion(t)

        return jax.lax.cond(self.spool_lag, lagged, expansion)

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
        xv = self.effective_spool(t, y)
        rates = swap_state_order(self.circuit(xv).vector_field(t, swap_state_order(y[:4])))
        if self.spool_motion is None:  # the lag integrated where it is on
            tau = jnp.where(self.spool_time_constant > 0, self._lag_time_constant(), 1.0)
            dxs = jnp.where(self.spool_lag, (self.commanded_spool(t) - y[4]) / tau, 0.0)
        else:
            dxs = jnp.zeros(())
        return jnp.concatenate([rates, jnp.reshape(dxs, (1,))])

    def state_scale(self):
        return jnp.concatenate([swap_state_order(self.circuit().state_scale()),
                                jnp.reshape(jnp.asarray(self.spool_stroke, float), (1,))])

    def outputs(self, t, y):
        """Spool position x_v, load pressure P_L = P_1 − P_2, load flow Q_L = (Q_1 − Q_2)/2,
        the flow Q_1 [m³/s] from the valve's A port into chamber 1 (what a flow
        meter in that line reads; the cylinder's cross-port leakage is inside the
        cylinder, behind it) and the rod force F = F_hyd − F_f [N], eq. (2.9)
        (what a load cell between rod and load reads, the piston's mass counted
        in the load's)."""
        xv = self.effective_spool(t, y)
        out = self.circuit(xv).outputs(t, swap_state_order(y[:4]))
        q1, q2 = out["valve.Q_A"], out["valve.Q_B"]
        return {"x_v": xv, "P_L": out["cylinder.P_L"], "Q_L": (q1 - q2) / 2, "Q_1": q1,
                "F": out["cylinder.F"]}

    def out_of_stroke(self, y):
        return self.circuit().out_of_stroke(swap_state_order(y[:4]))

    def pressure_out_of_range(self, y, margin):
        p = y[2:4]
        return jnp.any((p < self.supply.return_pressure - margin)
                       | (p > self.supply.supply_pressure + margin))
