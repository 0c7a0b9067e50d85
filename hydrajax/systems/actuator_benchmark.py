"""Grey-box valve–chamber–load model in scaled units, for records without units or sampling interval.

Physics (SI, before scaling): a critically centred valve feeds the actuator
chamber(s) of a load; with the load pressure P (the chamber pressure of a
single-acting actuator, or P_1 − P_2 of a symmetric double-acting one),

    Q = K x_v √(P_S − sgn(x_v) P)                   (orifice law, eqs. 2.1/3.2:
                                                     supply land for x_v > 0,
                                                     return land for x_v < 0)
    (V/β) dP/dt = Q − A ẋ − C_l P                   (chamber continuity, 2.6–2.7)
    m ẍ = A P − b ẋ − k x − μ sgn(ẋ)                (load, 2.9 and 5.12a)
    [(1 − φ) m ẍ = … + k_2 (x_2 − x) + b_2 (ẋ_2 − ẋ),
     φ m ẍ_2 = −k_2 (x_2 − x) − b_2 (ẋ_2 − ẋ)]     (a compliant load, below)

When the record gives neither units nor a sampling interval Δt, only groups of
these parameters can be identified. With the time τ counted in samples
(t = Δt·τ), the measured output p = P/c_p + p_0 (unknown output scale c_p
and offset p_0), the input u with x_v ∝ (u − u_0) (unknown input scale and
offset), and the velocity scaled so that both couplings of the hydraulic
spring–mass pair carry the same rate, the model becomes, in output units,

    dx/dτ = w
    (1 − φ) dw/dτ = ω (p − p_0) − 2ζω w − ω κ x − ω f_c tanh(w / w_ε) + φ h
    dx₂/dτ = w₂,  dw₂/dτ = −h,  h = ω₂² (x₂ − x) + 2ζ₂ω₂ (w₂ − w)
    dp/dτ = ω e^{γ (p − p_0)/p_s} [q − w − λ (p − p_0)]
    q     = q_o / √(1 + c q_o²)                     (flow limit 1/√c)
    q_o   = g_s d √max(1 − s(d)(p − p_0)/p_s, m),   s(d) = tanh(d/(|G| ε))
    d     = G [Δu − δ tanh(Δu/(|δ| + ε))],  Δu = u(τ − τ_d) − u_0   (opening, lap δ)
    g_s   = 1 + a s(d)                              (asymmetric orifice)

with ω = Δt·A√(β/(mV)) the hydraulic natural frequency per sample [rad/sample],
ζ = b/(2mω/Δt) the damping ratio, G the input gain (the flow gain, input scale
and velocity scale in one number, output units per input unit; negative when
the input is measured with the opposite sign), p_s the supply pressure in
output units measured from p_0. The remaining parameters are the candidate
effects of the baseline, each exactly off at 0: τ_d input delay (spool lag,
transport delay), δ valve lap (deadzone), a asymmetric flow gain, f_c Coulomb
friction, κ load stiffness (gravity or spring), λ chamber leakage, γ
pressure-dependent stiffness (entrained air), c flow saturation, φ the
compliantly attached fraction of the moving mass (with its mode's ω₂, ζ₂).

The flow saturation is not in the thesis: it is a smooth form of a supply that
delivers at most a given flow whatever the load pressure (a fixed-displacement
pump at full flow with its relief valve closed, or a valve at its rated flow;
Merritt, *Hydraulic Control Systems*, 1967, on flow-limited supplies). Where it
acts, the flow no longer falls as the load pressure rises, so the valve's
flow–pressure coefficient ∂q/∂p, which damps the hydraulic mode, goes to 0: the
mode rings at large openings. In steady flow at a constant opening (κ = 0,
p_s → ∞) the velocity is w = d/√(1 + c d²) (tested against that closed form).

The compliant load is not in the thesis either: a fraction φ of the moving
mass (the arm the actuator drives, say) is attached to the piston through a
spring and a damper instead of rigidly, the two-mass model of a compliant
load (Merritt, *Hydraulic Control Systems*, 1967, on structural compliance
and load resonance). Its own natural frequency is ω₂ = Δt √(k_2/(φ m))
[rad/sample] and its damping ratio ζ₂. The total momentum is that of the rigid load ((1 − φ) dw/dτ + φ dw₂/dτ is the
baseline's force), so at φ = 0 the piston's equation is the baseline's and
(x₂, w₂) only follow it. Coupled to the oil column, the load adds a second
mechanical mode to the hydraulic one: the pressure can ring at a lightly
damped frequency that the orifice's flow–pressure coefficient does not damp.

The linearised model is the transfer function (output per input, about
rest at u = u_0, p = p_0, p_s → ∞; derived in
:meth:`ActuatorBenchmarkSystem.linear_transfer_function`)

    P(s)/U(s) = G ω M(s) / (ω² + s M(s)),
    M(s) = (1 − φ) s + 2ζω + φ s (ω₂² + 2ζ₂ω₂ s)/(s² + 2ζ₂ω₂ s + ω₂²),

which for φ = 0 is the baseline's G ω (s + 2ζω) / (s² + 2ζω s + ω²).

The input is a C² cubic spline through the samples (knots at τ = 0, 1, …),
and the simulation starts from rest at the first sample: x = 0 and the
steady flow (dw/dτ = dp/dτ = 0) for the input held at its first value.
"""

from __future__ import annotations

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from .._checks import check, check_fields
from ..components.inputs.cubic_spline import CubicSplineSignal
from .base import AbstractSystem

#: Names of the candidate-effect fields, each "off" at 0.
#: Newton steps for the steady initial state (quadratic convergence from the
#: linear solution; the residual is checked by the tests).
INITIAL_NEWTON_STEPS = 12

EFFECT_FIELDS = ("input_delay", "valve_lap", "flow_asymmetry", "coulomb_friction",
                 "load_stiffness", "chamber_leakage", "air_stiffness", "flow_saturation",
                 "compliant_mass_fraction", "compliance_frequency", "compliance_damping_ratio")


class ActuatorBenchmarkSystem(AbstractSystem):
    """Valve + actuator chamber + load in scaled units (time in samples); see the module doc.

    States (x, w, p, x₂, w₂): scaled position [output unit·sample], scaled velocity
    [output unit], the output pressure p [output unit], and the scaled position and
    velocity of the compliantly attached mass (which follows the piston through its
    spring and damper, and acts on it only when φ > 0).

    Attributes:
        input: u(τ), the input signal over τ [samples] (a cubic spline through the samples).
        natural_frequency: ω [rad/sample], > 0.
        damping_ratio: ζ [-], > 0.
        input_gain: G [output unit / input unit], ≠ 0 (sign = sign of the static gain).
        input_offset: u_0, the input at which the valve is closed [input unit].
        output_offset: p_0, the output at rest [output unit].
        supply_pressure: p_s [output unit], > 0, measured from p_0.
        input_delay: τ_d [samples], >= 0 (0 = off).
        valve_lap: δ [input unit]: overlap of the lands (δ > 0, a smooth deadzone of
            width ≈ δ that shifts the opening by δ far from null) or underlap
            (δ < 0, extra gain near null); 0 = off.
        flow_asymmetry: a [-], |a| < 1, relative difference of the flow gain for
            openings of the two signs (0 = off).
        coulomb_friction: f_c [output unit], >= 0, Coulomb friction as a pressure (0 = off).
        load_stiffness: κ [1/sample], spring or gravity stiffness of the load (0 = off).
        chamber_leakage: λ [-], >= 0, leakage flow per unit pressure, relative to
            the velocity coupling (0 = off).
        air_stiffness: γ [-], stiffness ∝ exp(γ (p − p_0)/p_s) (entrained air; 0 = off).
        flow_saturation: c [1/output unit²], >= 0: the flow reaching the chamber is
            q/√(1 + c q²), at most 1/√c whatever the pressure (a supply that cannot
            deliver more, a valve at its rated flow; 0 = off).
        compliant_mass_fraction: φ [-] in [0, 1): the fraction of the moving mass
            attached through a spring and a damper (a compliant load; 0 = off, rigid).
        compliance_frequency: ω₂ [rad/sample], >= 0, natural frequency of the attached
            mass on its spring (acts only when φ > 0).
        compliance_damping_ratio: ζ₂ [-], >= 0, damping ratio of that spring–damper
            (acts only when φ > 0).
        sign_width: ε [input unit] of the smooth sign s(d) = tanh(d/(|G| ε)) in
            the orifice law and of the lap, > 0 (regularisation).
        velocity_width: w_ε [output unit] of the smoothed sign of the Coulomb
            friction, > 0 (regularisation).
        minimum_root: m [-] floor of the orifice root argument, > 0, reached only
            when |p − p_0| exceeds p_s (regularisation).
    """

    input: CubicSplineSignal
    natural_frequency: ArrayLike
    damping_ratio: ArrayLike
    input_gain: ArrayLike
    input_offset: ArrayLike = 0.0
    output_offset: ArrayLike = 0.0
    supply_pressure: ArrayLike = 100.0
    input_delay: ArrayLike = 0.0
    valve_lap: ArrayLike = 0.0
    flow_asymmetry: ArrayLike = 0.0
    coulomb_friction: ArrayLike = 0.0
    load_stiffness: ArrayLike = 0.0
    chamber_leakage: ArrayLike = 0.0
    air_stiffness: ArrayLike = 0.0
    flow_saturation: ArrayLike = 0.0
    compliant_mass_fraction: ArrayLike = 0.0
    compliance_frequency: ArrayLike = 0.0
    compliance_damping_ratio: ArrayLike = 0.0
    sign_width: ArrayLike = 1e-3
    velocity_width: ArrayLike = 1e-2
    minimum_root: ArrayLike = 1e-3

    state_names: ClassVar[tuple[str, ...]] = ("x", "w", "p", "x_2", "w_2")
    state_units: ClassVar[tuple[str, ...]] = ("output unit*sample", "output unit",
                                              "output unit", "output unit*sample",
                                              "output unit")
    output_units: ClassVar[dict] = {"u": "input unit", "q": "output unit"}

    units: ClassVar[dict] = {
        "natural_frequency": "rad/sample", "damping_ratio": "1",
        "input_gain": "output unit/input unit", "input_offset": "input unit",
        "output_offset": "output unit", "supply_pressure": "output unit",
        "input_delay": "sample", "valve_lap": "input unit", "flow_asymmetry": "1",
        "coulomb_friction": "output unit", "load_stiffness": "1/sample",
        "chamber_leakage": "1", "air_stiffness": "1",
        "flow_saturation": "1/output unit**2", "compliant_mass_fraction": "1",
        "compliance_frequency": "rad/sample", "compliance_damping_ratio": "1",
        "sign_width": "input unit",
        "velocity_width": "output unit", "minimum_root": "1"}

    def __check_init__(self):
        name = type(self).__name__
        check_fields(self, positive=("natural_frequency", "damping_ratio", "supply_pressure",
                                     "sign_width", "velocity_width", "minimum_root"),
                     nonnegative=("input_delay", "coulomb_friction", "chamber_leakage",
                                  "flow_saturation", "compliant_mass_fraction",
                                  "compliance_frequency", "compliance_damping_ratio"))
        check(name, "natural_frequency", self.natural_frequency, "rad/sample",
              lambda a: a < np.pi, "< π (below the Nyquist rate of the samples)")
        check(name, "input_gain", self.input_gain, self.units["input_gain"],
              lambda a: a != 0, "nonzero")
        check(name, "flow_asymmetry", self.flow_asymmetry, "1", lambda a: np.abs(a) < 1,
              "in (-1, 1)")
        check(name, "compliant_mass_fraction", self.compliant_mass_fraction, "1",
              lambda a: a < 1, "< 1 (part of the mass must move with the piston)")
        for field in ("input_offset", "output_offset", "valve_lap", "load_stiffness",
                      "air_stiffness"):  # any finite value
            check(name, field, getattr(self, field), self.units[field], lambda a: True, "real")

    @classmethod
    def from_samples(cls, u: ArrayLike, times: ArrayLike | None = None,
                     **parameters) -> ActuatorBenchmarkSystem:
        """The system driven by the sampled input ``u`` (n,), knots at ``times``
        [samples] (strictly increasing; default τ = 0, 1, …, n − 1)."""
        u = np.asarray(u, float)
        check("ActuatorBenchmarkSystem.from_samples", "u", u, "input unit",
              lambda a: a.ndim == 1 and a.shape[0] >= 3, "a 1-D array of at least 3 samples")
        times = np.arange(u.shape[0], dtype=float) if times is None else np.asarray(times, float)
        spline = CubicSplineSignal.through(times, u)
        return cls(spline, **parameters)

    # --- pieces ------------------------------------------------------------------
    def delayed_input(self, t):
        """u(τ − τ_d), held at the first sample before the record starts [input unit]."""
        t0 = self.input.knot_times[0]
        return self.input(jnp.maximum(t - self.input_delay, t0))

    def opening(self, t):
        """d = G [Δu − δ tanh(Δu/(|δ| + ε))] [output unit]."""
        du = self.delayed_input(t) - self.input_offset
        lap = self.valve_lap
        return self.input_gain * (du - lap * jnp.tanh(du / (jnp.abs(lap) + self.sign_width)))

    def valve_flow(self, d, p):
        """q(d, p) [output unit]: the orifice law with supply p_s, saturated at
        1/√c (see module doc)."""
        s = jnp.tanh(d / (self.sign_width * jnp.abs(self.input_gain)))
        root = jnp.sqrt(jnp.maximum(1.0 - s * (p - self.output_offset) / self.supply_pressure,
                                    self.minimum_root))
        q = (1.0 + self.flow_asymmetry * s) * d * root
        return q / jnp.sqrt(1.0 + self.flow_saturation * q**2)

    # --- AbstractSystem ------------------------------------------------------------
    def initial_state(self):
        """Rest at the first sample: x = 0 and (w, p) in steady flow for the input
        held at its first value (dw/dτ = dp/dτ = 0, solved by Newton's method,
        :data:`INITIAL_NEWTON_STEPS` steps from the linear solution); the attached
        mass moves with the piston (x₂ = x, w₂ = w: its spring and damper are relaxed)."""
        t0 = self.input.knot_times[0]
        x0 = jnp.zeros(())

        def rates(z):
            return self.vector_field(t0, jnp.stack([x0, z[0], z[1], x0, z[0]]))[1:3]

        def newton(_, z):
            (a, b), (c, d) = jax.jacfwd(rates)(z)
            r = rates(z)
            det = a * d - b * c
            return z - jnp.stack([d * r[0] - b * r[1], a * r[1] - c * r[0]]) / det

        d0 = self.opening(t0)
        z = jnp.stack([d0, self.output_offset + 2.0 * self.damping_ratio * d0])
        z = jax.lax.fori_loop(0, INITIAL_NEWTON_STEPS, newton, z)
        return jnp.stack([x0, z[0], z[1], x0, z[0]])

    def steady_residual(self):
        """(dw/dτ, dp/dτ, dw₂/dτ) at the initial state [output unit/sample] (should be ≈ 0)."""
        rates = self.vector_field(self.input.knot_times[0], self.initial_state())
        return rates[jnp.array([1, 2, 4])]

    def vector_field(self, t, y):
        x, w, p, x2, w2 = y[0], y[1], y[2], y[3], y[4]
        om, dp = self.natural_frequency, p - self.output_offset
        q = self.valve_flow(self.opening(t), p)
        om2, phi = self.compliance_frequency, self.compliant_mass_fraction
        coupling = om2 * (om2 * (x2 - x) + 2.0 * self.compliance_damping_ratio * (w2 - w))
        force = om * (dp - 2.0 * self.damping_ratio * w - self.load_stiffness * x
                      - self.coulomb_friction * jnp.tanh(w / self.velocity_width))
        dw = (force + phi * coupling) / (1.0 - phi)
        stiff = jnp.exp(self.air_stiffness * dp / self.supply_pressure)
        dpdt = om * stiff * (q - w - self.chamber_leakage * dp)
        return jnp.stack([w, dw, dpdt, w2, -coupling])

    def state_scale(self):
        return jnp.ones(5)

    def outputs(self, t, y):
        return {"u": self.delayed_input(t), "q": self.valve_flow(self.opening(t), y[2])}

    def out_of_stroke(self, y):
        return jnp.asarray(False)

    def pressure_out_of_range(self, y, margin):
        return jnp.asarray(False)

    # --- linearisation -------------------------------------------------------------
    def linear_transfer_function(self, s: ArrayLike) -> Array:
        """P(s)/U(s) linearised about rest (p_s → ∞; every effect off but the compliant
        load).

        In Laplace form, with the coupling h(s) = ω₂²/s + 2ζ₂ω₂ between the
        velocities: the attached mass moves at W₂ = h W/(s + h), so the coupling
        force is −φ h s W/(s + h); the piston's equation gives ω P = M(s) W with
        M(s) = (1 − φ) s + 2ζω + φ h s/(s + h), and the chamber's s P = ω (G U − W),
        hence P/U = G ω M/(ω² + s M) (module doc)."""
        s = jnp.asarray(s)
        om, z = self.natural_frequency, self.damping_ratio
        phi, om2, z2 = (self.compliant_mass_fraction, self.compliance_frequency,
                        self.compliance_damping_ratio)
        den = s**2 + 2 * z2 * om2 * s + om2**2  # 0 only at s = 0 with no spring (ω₂ = 0),
        attached = s * (om2**2 + 2 * z2 * om2 * s) / jnp.where(den == 0, 1.0, den)  # → 0
        m = (1 - phi) * s + 2 * z * om + phi * attached
        return self.input_gain * om * m / (om**2 + s * m)
