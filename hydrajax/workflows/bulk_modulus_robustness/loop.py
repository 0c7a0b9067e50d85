"""The closed loop of the bulk-modulus robustness study (thesis Chapter 5): one
parameter set shared by the sweep configs, the study and the tests.

Section 5.5 of the thesis gives the load, the gains and the nominal bulk
modulus; it does not give the valve or the cylinder. The set below is chosen
so that both reference trajectories are feasible at β_nom with the spool inside
±L and both chamber pressures inside (P_R, P_S) (the margins are measured by
:func:`feasibility_margins`, recorded in ``docs/controller.md``):

* cylinder: double-rod (A_1 = A_2 = 5.0e-4 m², ≈ 25 mm bore minus rod), stroke
  S = 0.25 m (x_p ∈ ±0.125 m), V_i0 = A·S/2 + 2.5e-5 m³ of line volume
  = 8.75e-5 m³ per chamber at mid-stroke, cross-port leakage
  R_ip = 1.0e-12 m³/(s·Pa) (a hydrostatic, low-friction cylinder), no friction;
* valve: critically centred, α = 1.0e-3 m²/(s·Pa^½) (C_d w √(2/ρ) with
  C_d = 0.61, ρ = 850 kg/m³, w ≈ 34 mm), spool stroke L = 1.0 mm: ≈ 160 L/min
  at 7 MPa per land;
* supply: P_S = 21 MPa, P_R = 0.3 MPa.

The plant starts on the reference: x_p(0) = x_d(0), ẋ_p(0) = ẋ_d(0) and the
pressures such that F(0) = F_d(0) (so e = ė = y = 0 at t = 0), with
P_1 + P_2 = P_S + P_R. Errors are then caused by the trajectory only, not by
an initial mismatch.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...components.actuators.cylinder import DoubleActingCylinder
from ...components.controllers.feedback_linearising import FeedbackLinearisingController
from ...components.controllers.nominal import NominalPlant
from ...components.controllers.pid import PIDController
from ...components.controllers.singular_perturbation import SingularPerturbationController
from ...components.inputs.cubic_spline import CubicSplineSignal
from ...components.inputs.derivatives import time_derivatives
from ...components.inputs.sine import Sine
from ...components.loads.mass_spring_damper import MassSpringDamper
from ...components.supply import Supply
from ...components.valves.proportional import UnifiedProportionalValve
from ...kernel.solver import SolverSettings
from ...systems.integral_action import IntegralActionSystem
from ...systems.valve_cylinder import ValveCylinderSystem

# --- Section 5.5 of the thesis --------------------------------------------------
MASS = 12.0  #: m [kg]
DAMPING = 20.0  #: b [N·s/m]
STIFFNESS = 50e3  #: k [N/m]
NATURAL_FREQUENCY = 40 * np.pi  #: ω_n, error bandwidth [rad/s]
DAMPING_RATIO = 0.71  #: ζ [-]
FORCE_GAIN = 1.0e-6  #: K [m²/(N·s)]
NOMINAL_BULK_MODULUS = 6.9e8  #: β_nom [Pa]

# --- valve, cylinder and supply (not in the thesis; see the module docstring) ---
AREA = 5.0e-4  #: A_1 = A_2 [m²]
STROKE = 0.25  #: S [m]
LINE_VOLUME = 2.5e-5  #: volume of each chamber's line and fittings [m³]
VOLUME = AREA * STROKE / 2 + LINE_VOLUME  #: V_i0 at mid-stroke [m³]
LEAKAGE = 1.0e-12  #: R_ip [m³/(s·Pa)]
FLOW_COEFFICIENT = 1.0e-3  #: α [m²/(s·Pa^½)]
SPOOL_STROKE = 1.0e-3  #: L [m]
SUPPLY_PRESSURE = 21e6  #: P_S [Pa]
RETURN_PRESSURE = 0.3e6  #: P_R [Pa]
COMMAND_LIMIT = 2 * SPOOL_STROKE  #: largest |x_v| a controller commands [m]

# --- reference trajectories ------------------------------------------------------
SINE_AMPLITUDE = 0.05  #: [m] (Figure 5.3)
SINE_FREQUENCY = 10.0  #: [Hz]
#: Large-displacement trajectory (Figure 5.5): one period [s] of knots (t, x [m]):
#: a steep ramp to +0.1 m, a hold, a steep ramp to −0.1 m, a hold, then a
#: periodic motion of ±0.06 m at 5 Hz; periodic spline, repeated.
SPLINE_KNOTS = (
    (0.00, 0.05, 0.10, 0.15, 0.20, 0.30, 0.35, 0.40, 0.45, 0.50,
     0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85, 0.90, 0.95, 1.00),
    (0.0, 0.0, 0.05, 0.095, 0.10, 0.10, 0.05, -0.05, -0.095, -0.10,
     -0.10, -0.04, 0.06, 0.0, -0.06, 0.0, 0.06, 0.0, -0.03, 0.0),
)
SPLINE_PERIOD = 1.0  #: [s]

#: Integration settings used for the Chapter 5 runs (scaled-state tolerances).
SETTINGS = SolverSettings("tsit5", rtol=1e-8, atol=1e-10, max_steps=200_000)


def sine_reference() -> Sine:
    """x_d = 0.05 sin(2π·10 t) [m]."""
    return Sine(SINE_AMPLITUDE, SINE_FREQUENCY)


def spline_reference() -> CubicSplineSignal:
    """The periodic C² large-displacement trajectory of ``SPLINE_KNOTS`` [m]."""
    return CubicSplineSignal.through(*SPLINE_KNOTS, boundary="periodic")


@functools.lru_cache(maxsize=None)
def reference(name: str):
    """``"sine"`` or ``"spline"``; returns (signal, period [s]) (one shared, immutable
    signal per name)."""
    if name == "sine":
        return sine_reference(), 1.0 / SINE_FREQUENCY
    if name == "spline":
        return spline_reference(), SPLINE_PERIOD
    raise ValueError(f"reference(name={name!r}): expected 'sine' or 'spline'")


def components(bulk_modulus=NOMINAL_BULK_MODULUS):
    """(valve, cylinder, load, supply) of the Chapter 5 plant with β [Pa]."""
    valve = UnifiedProportionalValve.symmetric(FLOW_COEFFICIENT, SPOOL_STROKE, 0.0)
    cylinder = DoubleActingCylinder(jnp.array([AREA, AREA]), jnp.array([VOLUME, VOLUME]),
                                    STROKE, bulk_modulus, LEAKAGE)
    load = MassSpringDamper(MASS, DAMPING, STIFFNESS)
    supply = Supply(SUPPLY_PRESSURE, RETURN_PRESSURE)
    return valve, cylinder, load, supply


def nominal_plant() -> NominalPlant:
    """The controllers' model: the plant's parameters, β excluded."""
    valve, cylinder, load, supply = components()
    return NominalPlant.from_components(valve, cylinder, load, supply)


def gains(natural_frequency=NATURAL_FREQUENCY, damping_ratio=DAMPING_RATIO):
    """(k_p, k_v) = (ω_n², 2ζω_n), eq. (5.16)."""
    return natural_frequency**2, 2 * damping_ratio * natural_frequency


def singular_perturbation_controller(ref, position_gain=None, velocity_gain=None,
                                     force_gain=FORCE_GAIN):
    kp, kv = gains()
    return SingularPerturbationController(
        nominal_plant(), ref, kp if position_gain is None else position_gain,
        kv if velocity_gain is None else velocity_gain, force_gain, COMMAND_LIMIT)


def feedback_linearising_controller(ref):
    """Same k_p, k_v; force-error rate λ = β_nom K (the SP loop's rate at β_nom)."""
    kp, kv = gains()
    return FeedbackLinearisingController(nominal_plant(), ref, kp, kv,
                                         NOMINAL_BULK_MODULUS * FORCE_GAIN,
                                         NOMINAL_BULK_MODULUS, COMMAND_LIMIT)


def pid_gains(bulk_modulus=NOMINAL_BULK_MODULUS):
    """(K_P, K_I, K_D, 1/G_v) of the PID baseline, tuned on the linearised plant at
    mid-stroke and null at ``bulk_modulus`` (β_nom by default).

    Linearised, ẋ_p ≈ G_v x_v filtered by the hydraulic resonance, G_v = K_q/A with
    K_q = α √((P_S − P_R)/2), ω_h = 2A √(β/(m V_t)) and ζ_h = (R_ip/A) √(β m/V_t) (3.9,
    K_c = 0 for a critically centred valve at null). The position loop
    K_P G_v /(s (s²/ω_h² + 2ζ_h s/ω_h + 1)) has its phase crossover at ω_h with gain
    K_P G_v/(2ζ_h ω_h); a 6 dB gain margin gives K_P = ζ_h ω_h/G_v and the crossover
    ω_c = K_P G_v. K_I = K_P ω_c/10 (integral corner a decade below crossover);
    K_D = 0, since derivative action raises the loop gain at the lightly damped
    resonance; the velocity feed-forward 1/G_v carries the tracking."""
    v_t = 2 * VOLUME
    kq = FLOW_COEFFICIENT * np.sqrt((SUPPLY_PRESSURE - RETURN_PRESSURE) / 2)
    gv = kq / AREA
    wh = 2 * AREA * np.sqrt(bulk_modulus / (MASS * v_t))
    zh = LEAKAGE / AREA * np.sqrt(bulk_modulus * MASS / v_t)
    kp = zh * wh / gv
    wc = kp * gv
    return kp, kp * wc / 10, 0.0, 1.0 / gv


def pid_controller(ref):
    """The PID baseline (:func:`pid_gains` at β_nom) on reference ``ref``."""
    kp, ki, kd, ff = pid_gains()
    return PIDController(ref, kp, ki, kd, ff, COMMAND_LIMIT)


@eqx.filter_jit
def _start_derivatives(ref):
    return time_derivatives(ref, 0.0, 2)


def initial_state(ref, supply=None, areas=(AREA, AREA)):
    """(x_p, ẋ_p, (P_1, P_2)) on the reference at t = 0: F(0) = F_d(0).

    Python floats, also when called while tracing (a sweep builder under ``jit``):
    the reference is data, its derivatives at t = 0 are evaluated at once (one
    compiled call, ≈ 0.5 ms)."""
    with jax.ensure_compile_time_eval():
        xd, vd, ad = (float(v) for v in _start_derivatives(ref))
    force = MASS * ad + DAMPING * vd + STIFFNESS * xd
    ps, pr = SUPPLY_PRESSURE, RETURN_PRESSURE
    a1, a2 = areas
    # A_1 P_1 − A_2 P_2 = F, P_1 + P_2 = P_S + P_R
    p2 = (a1 * (ps + pr) - force) / (a1 + a2)
    p1 = ps + pr - p2
    return xd, vd, (p1, p2)


def system(ref, bulk_modulus=NOMINAL_BULK_MODULUS, controller=None, start="on_reference",
           valve=None):
    """The closed loop on ``ref`` with plant bulk modulus β [Pa] (default: SP controller).

    ``start="on_reference"`` (default) starts on the reference (:func:`initial_state`);
    ``"at_rest"`` starts at x_p = x_d(0), ẋ_p = 0 with both pressures at
    (P_S + P_R)/2, so that the error has an initial transient ė(0) = −ẋ_d(0).
    ``valve`` replaces the plant's valve (e.g. a leaking servovalve) while the
    controller keeps its nominal, leak-free model. A PID controller's loop is
    wrapped in :class:`~hydrajax.systems.integral_action.IntegralActionSystem`."""
    plant_valve, cylinder, load, supply = components(bulk_modulus)
    ctrl = singular_perturbation_controller(ref) if controller is None else controller
    x0, v0, p0 = initial_state(ref)
    if start == "at_rest":
        mid = (SUPPLY_PRESSURE + RETURN_PRESSURE) / 2
        v0, p0 = 0.0, (mid, mid)
    elif start != "on_reference":
        raise ValueError(f"system(start={start!r}): expected 'on_reference' or 'at_rest'")
    plant = ValveCylinderSystem(plant_valve if valve is None else valve, cylinder, load, supply,
                                ctrl, x0, v0, jnp.array(p0))
    if isinstance(ctrl, PIDController):
        return IntegralActionSystem(plant, ref)
    return plant


def controller_for(kind: str, ref):
    """``"singular_perturbation"``, ``"feedback_linearising"`` or ``"pid"`` on ``ref``."""
    if kind == "singular_perturbation":
        return singular_perturbation_controller(ref)
    if kind == "feedback_linearising":
        return feedback_linearising_controller(ref)
    if kind == "pid":
        return pid_controller(ref)
    raise ValueError(f"controller_for(kind={kind!r}): expected 'singular_perturbation', "
                     "'feedback_linearising' or 'pid'")
