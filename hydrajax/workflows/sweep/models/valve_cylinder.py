"""Open-loop valve + symmetric cylinder + mass load under a sinusoidal spool
command (the system of thesis Figure 3.2, Sections 3.3–3.4).

Two models share one parameter namespace, so that a sweep can compare them
scenario by scenario:

* ``valve_cylinder`` — the full compressible model
  (:class:`~hydrajax.systems.ValveCylinderSystem` with a matched symmetric
  :class:`~hydrajax.components.UnifiedProportionalValve`, eqs. 2.4–2.9, 3.4);
* ``incompressible`` — the simplified model of eq. (3.3)
  (:class:`~hydrajax.systems.IncompressibleSystem` with the corresponding
  :class:`~hydrajax.components.PiecewiseLinearValve`).

The excitation is x_v = A_v sin(2π f t + φ) + offset. The frequency is given
either in Hz (``input.frequency``) or relative to the hydraulic natural
frequency f_h = ω_h/2π of eq. (3.9) (``input.frequency_ratio`` = f/f_h), the
non-dimensional frequency of Section 3.3.
"""

from __future__ import annotations

import math

import numpy as np

from ....components import (
    DoubleActingCylinder,
    MassSpringDamper,
    OpenLoop,
    PiecewiseLinearValve,
    Sine,
    Supply,
    UnifiedProportionalValve,
)
from ....systems import IncompressibleSystem, ValveCylinderSystem, hydraulic_natural_frequency
from .base import REQUIRED, AbstractModelBuilder, Derived, ParamSpec, register_model

#: The parameters of the open-loop valve–cylinder family, by path.
PARAMETERS = {
    "valve.flow_coefficient": ParamSpec("m^2.5/kg^0.5", "α = C_d w √(2/ρ), valve flow coefficient", REQUIRED, lower=0.0),
    "valve.spool_stroke": ParamSpec("m", "L, spool travel to full opening", REQUIRED, lower=0.0),
    "valve.lap": ParamSpec("m", "ε, lap of all four lands (matched symmetric spool; > 0 underlap, < 0 overlap)", 0.0),
    "valve.transition_pressure": ParamSpec("Pa", "laminar-transition pressure of the orifice law (0 = turbulent law)", 0.0, lower=0.0, lower_inclusive=True),
    "supply.supply_pressure": ParamSpec("Pa", "P_S, supply pressure", REQUIRED, lower=0.0),
    "supply.return_pressure": ParamSpec("Pa", "P_R, return pressure", 0.0, lower=0.0, lower_inclusive=True),
    "cylinder.area": ParamSpec("m^2", "A_p, piston area (both sides)", REQUIRED, lower=0.0),
    "cylinder.total_volume": ParamSpec("m^3", "V_t, total volume of both chambers with lines at mid-stroke", REQUIRED, lower=0.0),
    "cylinder.stroke": ParamSpec("m", "S, piston stroke", REQUIRED, lower=0.0),
    "cylinder.bulk_modulus": ParamSpec("Pa", "β, effective bulk modulus", REQUIRED, lower=0.0),
    "cylinder.leakage_coefficient": ParamSpec("m^3/(s Pa)", "R_ip, cross-piston leakage coefficient", 0.0, lower=0.0, lower_inclusive=True),
    "cylinder.coulomb_friction": ParamSpec("N", "μ, Coulomb friction force", 0.0, lower=0.0, lower_inclusive=True),
    "cylinder.viscous_friction": ParamSpec("N s/m", "b_f, viscous friction", 0.0, lower=0.0, lower_inclusive=True),
    "cylinder.friction_velocity": ParamSpec("m/s", "v_s, smoothing width of the Coulomb sign", 0.0, lower=0.0, lower_inclusive=True),
    "cylinder.constant_volume": ParamSpec("1", "freeze chamber volumes at V_t/2 (eq. 3.5)", False, kind="bool"),
    "load.mass": ParamSpec("kg", "m, piston plus load mass", REQUIRED, lower=0.0),
    "load.damping": ParamSpec("N s/m", "b, load damping", 0.0, lower=0.0, lower_inclusive=True),
    "load.stiffness": ParamSpec("N/m", "k, load stiffness", 0.0, lower=0.0, lower_inclusive=True),
    "input.amplitude": ParamSpec("m", "A_v, spool-command amplitude", REQUIRED, lower=0.0),
    "input.frequency": ParamSpec("Hz", "f, spool-command frequency (give this or input.frequency_ratio)", None, lower=0.0),
    "input.frequency_ratio": ParamSpec("1", "f/f_h, spool-command frequency over the hydraulic natural frequency of eq. (3.9)", None, lower=0.0),
    "input.phase": ParamSpec("rad", "φ, phase of the spool command", 0.0),
    "input.offset": ParamSpec("m", "spool-command offset", 0.0),
}


class AbstractOpenLoopFamily(AbstractModelBuilder):
    parameters = PARAMETERS

    @staticmethod
    def natural_frequency(p):
        """f_h = ω_h/2π [Hz], eq. (3.9)."""
        w = hydraulic_natural_frequency(p["cylinder.area"], p["cylinder.bulk_modulus"],
                                        p["load.mass"], p["cylinder.total_volume"])
        return w / (2 * math.pi)

    def excitation_frequency(self, p):
        if "input.frequency_ratio" in p:
            return p["input.frequency_ratio"] * self.natural_frequency(p)
        return p["input.frequency"]

    def consistency_errors(self, p):
        errors = []
        given = [k for k in ("input.frequency", "input.frequency_ratio") if k in p]
        if len(given) != 1:
            errors.append(("input", "expected exactly one of input.frequency [Hz] and "
                                    f"input.frequency_ratio [1] (got {len(given)})"))
        lap, stroke = p["valve.lap"], p["valve.spool_stroke"]
        bad = np.abs(lap) >= stroke
        if np.any(bad):
            errors.append(("valve.lap", f"expected |valve.lap| < valve.spool_stroke (got lap "
                                        f"{first_offender(lap, bad)} m with spool_stroke {first_offender(stroke, bad)} m)"))
        ps, pr = p["supply.supply_pressure"], p["supply.return_pressure"]
        bad = ps <= pr
        if np.any(bad):
            errors.append(("supply.supply_pressure", "expected supply.supply_pressure > supply.return_pressure "
                                                     f"(got {first_offender(ps, bad)} Pa <= {first_offender(pr, bad)} Pa)"))
        return errors

    def derived(self, p):
        fh = self.natural_frequency(p)
        f = self.excitation_frequency(p)
        return {
            "excitation_frequency": Derived(f, "Hz", "spool-command frequency", "f"),
            "frequency_ratio": Derived(f / fh, "1", "frequency over the hydraulic natural "
                                                    "frequency", "f/f_h"),
            "natural_frequency": Derived(fh, "Hz", "f_h = ω_h/2π, eq. (3.9)", "f_h"),
        }

    def cost_hint(self, p):
        # Steps ∝ (duration)·max(f_h, f) = periods·max(f_h/f, 1): low f/f_h costs most.
        ratio = np.asarray(self.derived(p)["frequency_ratio"].value, float)
        return np.maximum(1.0 / ratio, 1.0)

    @staticmethod
    def components(p):
        cylinder = DoubleActingCylinder.symmetric(
            p["cylinder.area"], p["cylinder.total_volume"], p["cylinder.stroke"],
            p["cylinder.bulk_modulus"], p["cylinder.leakage_coefficient"],
            constant_volume=bool(p["cylinder.constant_volume"]),
            coulomb_friction=p["cylinder.coulomb_friction"],
            viscous_friction=p["cylinder.viscous_friction"],
            friction_velocity=p["cylinder.friction_velocity"])
        load = MassSpringDamper(p["load.mass"], p["load.damping"], p["load.stiffness"])
        supply = Supply(p["supply.supply_pressure"], p["supply.return_pressure"])
        return cylinder, load, supply


def first_offender(values, mask):
    """The first value of ``values`` where ``mask`` is true, formatted ``:g`` (for messages)."""
    mask = np.asarray(mask)
    return f"{np.broadcast_to(np.asarray(values), mask.shape).ravel()[np.argmax(mask.ravel())]:g}"


@register_model("valve_cylinder")
class FullValveCylinderModel(AbstractOpenLoopFamily):
    """Full compressible model: ValveCylinderSystem + UnifiedProportionalValve."""

    def build(self, p):
        cylinder, load, supply = self.components(p)
        valve = UnifiedProportionalValve.symmetric(p["valve.flow_coefficient"], p["valve.spool_stroke"],
                                                   p["valve.lap"], p["valve.transition_pressure"])
        signal = Sine(p["input.amplitude"], self.excitation_frequency(p), p["input.phase"], p["input.offset"])
        return ValveCylinderSystem(valve, cylinder, load, supply, OpenLoop(signal))


@register_model("incompressible")
class IncompressibleValveCylinderModel(AbstractOpenLoopFamily):
    """Simplified model (3.3): IncompressibleSystem + PiecewiseLinearValve.

    Uses the same parameters as ``valve_cylinder``; β, V_t and the transition
    pressure do not enter the dynamics (β and V_t still set f_h for
    ``input.frequency_ratio``)."""

    def build(self, p):
        cylinder, load, supply = self.components(p)
        valve = PiecewiseLinearValve(p["valve.flow_coefficient"], p["valve.spool_stroke"],
                                     p["valve.lap"], p["valve.lap"])
        signal = Sine(p["input.amplitude"], self.excitation_frequency(p), p["input.phase"], p["input.offset"])
        return IncompressibleSystem(valve, cylinder, load, supply, OpenLoop(signal))
