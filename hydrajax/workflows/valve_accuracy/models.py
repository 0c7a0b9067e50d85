"""The Chapter 3 accuracy models: the open-loop valve–cylinder family of
:mod:`hydrajax.workflows.sweep.models.valve_cylinder` with the options the accuracy study needs.

* ``ch3_full`` — the full compressible model (eqs. 3.2, 3.4, or 3.6 with
  ``cylinder.constant_volume = true``);
* ``ch3_simplified`` — the simplified model the valve law (3.3) was derived
  under (incompressible fluid, Section 2.4).

Both read every parameter of ``valve_cylinder`` plus:

* ``valve.flow_pressure_coefficient`` K_c [m³/(s Pa)] — the linear valve
  coefficient of (3.1), used only in ζ_h of eq. (3.9) (required: the thesis
  states it, 1.9e-12 m³/(s Pa) for the nominal system of Section 3.4);
* ``valve.lap_ratio`` ε/L [1] (optional) — the lap as a fraction of the spool
  stroke, instead of ``valve.lap``;
* ``cylinder.damping_ratio`` ζ_h [1] (optional) — set the cross-piston leakage
  R_ip from ζ_h by inverting eq. (3.9): R_ip = ζ_h A √(V_t/(β m)) − K_c, instead
  of ``cylinder.leakage_coefficient``;
* ``initial.centred`` (bool) — start the piston at x_p(0) = −D/2, where D is the
  quasi-static (no-load, P_L = 0 in eq. 3.3) piston travel over the first half
  period of the sine command, so that the periodic motion is centred on
  mid-stroke; from x_p(0) = 0 the mean position would sit at +D/2 (≈ the
  velocity amplitude over ω). The start is clipped to the stroke, |x_p(0)| <= S/2;
* ``initial.position`` x_p(0) [m] — an explicit start otherwise (default 0).

The derived quantities written for every scenario add ω_h [rad/s] and ζ_h of
eq. (3.9), the centred start −D/2 [m], the stroke use D/S [1] (> 1: the
piston cannot stay in the stroke) and the start x_p(0) the models use [m].
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from ...components import OpenLoop, PiecewiseLinearValve, Sine, UnifiedProportionalValve
from ...systems import (
    IncompressibleSystem,
    ValveCylinderSystem,
    hydraulic_damping_ratio,
    hydraulic_natural_frequency,
)
from ..sweep.models import REQUIRED, Derived, ParamSpec, register_model
from ..sweep.models.valve_cylinder import PARAMETERS as _BASE
from ..sweep.models.valve_cylinder import first_offender, AbstractOpenLoopFamily

#: Midpoint nodes per half period for the quasi-static travel D (the integrand
#: has kinks at the land openings, so the midpoint rule's error is O(1/n²)).
TRAVEL_QUADRATURE_POINTS = 1024

PARAMETERS = dict(_BASE)
PARAMETERS.update({
    "valve.flow_pressure_coefficient": ParamSpec(
        "m^3/(s Pa)", "K_c, flow-pressure coefficient of the linear valve law (3.1); enters ζ_h (3.9) only",
        REQUIRED, lower=0.0, lower_inclusive=True),
    "valve.lap_ratio": ParamSpec(
        "1", "ε/L, lap over spool stroke (give this or valve.lap; > 0 underlap, < 0 overlap)", None),
    "cylinder.damping_ratio": ParamSpec(
        "1", "ζ_h of eq. (3.9); sets R_ip = ζ_h A √(V_t/(β m)) − K_c (give this or "
             "cylinder.leakage_coefficient)", None, lower=0.0),
    "initial.centred": ParamSpec(
        "1", "start at x_p(0) = −D/2 (D: quasi-static travel over the first half period) so the "
             "motion is centred on mid-stroke", False, kind="bool"),
    "initial.position": ParamSpec("m", "x_p(0), piston start from mid-stroke (when not centred)", 0.0),
})


class _Ch3Family(AbstractOpenLoopFamily):
    parameters = PARAMETERS

    @staticmethod
    def lap(p):
        """ε [m]."""
        if p.get("valve.lap_ratio") is not None:
            return p["valve.lap_ratio"] * p["valve.spool_stroke"]
        return p["valve.lap"]

    @staticmethod
    def leakage(p):
        """R_ip [m³/(s Pa)], given or from ζ_h (eq. 3.9 inverted)."""
        if p.get("cylinder.damping_ratio") is None:
            return p["cylinder.leakage_coefficient"]
        a, beta, m, vt = (p["cylinder.area"], p["cylinder.bulk_modulus"], p["load.mass"],
                          p["cylinder.total_volume"])
        return p["cylinder.damping_ratio"] * a * (vt / (beta * m)) ** 0.5 - p["valve.flow_pressure_coefficient"]

    def quasi_static_travel(self, p):
        """D [m]: ∫ over the first half period of Q_L(x_v, P_L = 0)/A dt, eq. (3.3)."""
        lap, stroke = self.lap(p), p["valve.spool_stroke"]
        dp = p["supply.supply_pressure"] - p["supply.return_pressure"]
        n = TRAVEL_QUADRATURE_POINTS
        args = [jnp.asarray(v, float) for v in (p["input.amplitude"], p["input.offset"], lap, stroke)]
        shape = jnp.broadcast_shapes(*(a.shape for a in args))
        amp, off, lap, stroke = (jnp.broadcast_to(a, shape).reshape(1, -1) for a in args)
        theta = (jnp.arange(n) + 0.5) * (math.pi / n)
        xv = amp * jnp.sin(theta)[:, None] + off
        gain = p["valve.flow_coefficient"] * (dp / 2) ** 0.5
        q = jnp.mean(jnp.clip(xv + lap, 0.0, stroke) - jnp.clip(-xv + lap, 0.0, stroke), axis=0)
        q = gain * q.reshape(shape)
        omega = 2 * math.pi * self.excitation_frequency(p)
        return q * math.pi / omega / p["cylinder.area"]

    def initial_position(self, p):
        if not p.get("initial.centred", False):
            return p["initial.position"]
        half = p["cylinder.stroke"] / 2
        return -jnp.minimum(self.quasi_static_travel(p) / 2, half)

    def consistency_errors(self, p):
        errors = super().consistency_errors({**p, "valve.lap": np.asarray(self.lap(p))})
        if p.get("valve.lap_ratio") is not None and np.any(np.asarray(p["valve.lap"]) != 0):
            errors.append(("valve.lap", "give valve.lap or valve.lap_ratio, not both (got lap "
                                        f"{first_offender(p['valve.lap'], np.asarray(p['valve.lap']) != 0)} m)"))
        if p.get("cylinder.damping_ratio") is not None:
            leak0 = np.asarray(p["cylinder.leakage_coefficient"])
            if np.any(leak0 != 0):
                errors.append(("cylinder.leakage_coefficient",
                               "give cylinder.leakage_coefficient or cylinder.damping_ratio, not both"))
            r = np.asarray(self.leakage(p))
            bad = r < 0
            if np.any(bad):
                zmin = np.asarray(hydraulic_damping_ratio(p["cylinder.area"], p["cylinder.bulk_modulus"],
                                                          p["load.mass"], p["cylinder.total_volume"], 0.0,
                                                          p["valve.flow_pressure_coefficient"]))
                errors.append(("cylinder.damping_ratio",
                               f"expected >= K_c/A·√(βm/V_t) = {first_offender(zmin, bad)} so that R_ip >= 0 (got "
                               f"{first_offender(p['cylinder.damping_ratio'], bad)})"))
        if p.get("initial.centred", False) and np.any(np.asarray(p["initial.position"]) != 0):
            errors.append(("initial.position", "give initial.position or initial.centred = true, not both"))
        return errors

    def derived(self, p):
        out = dict(super().derived(p))
        a, beta, m, vt = (p["cylinder.area"], p["cylinder.bulk_modulus"], p["load.mass"],
                          p["cylinder.total_volume"])
        out["omega_h"] = Derived(hydraulic_natural_frequency(a, beta, m, vt), "rad/s",
                                 "ω_h = 2A√(β/(m V_t)), eq. (3.9)", "ω_h")
        out["zeta_h"] = Derived(hydraulic_damping_ratio(a, beta, m, vt, self.leakage(p),
                                                        p["valve.flow_pressure_coefficient"]),
                                "1", "ζ_h = (R_ip + K_c)/A·√(βm/V_t), eq. (3.9)", "ζ_h")
        out["leakage_coefficient"] = Derived(self.leakage(p), "m^3/(s Pa)",
                                             "R_ip used (given, or from ζ_h)", "R_ip")
        d = self.quasi_static_travel(p)
        out["centred_start"] = Derived(-d / 2, "m", "−D/2: the centred start (D: quasi-static "
                                       "travel over half a period, eq. 3.3 at P_L = 0)", "−D/2")
        out["stroke_use"] = Derived(d / p["cylinder.stroke"], "1",
                                    "D/S: quasi-static travel over the stroke", "D/S")
        out["initial_position"] = Derived(self.initial_position(p), "m",
                                          "x_p(0): the centred start −D/2 clipped to the "
                                          "stroke, or initial.position", "x_p(0)")
        return out

    def components(self, p):
        cylinder, load, supply = super().components({**p, "cylinder.leakage_coefficient": self.leakage(p)})
        return cylinder, load, supply

    def signal(self, p):
        return Sine(p["input.amplitude"], self.excitation_frequency(p), p["input.phase"], p["input.offset"])


@register_model("ch3_full")
class Ch3FullModel(_Ch3Family):
    """Full model: ValveCylinderSystem + matched UnifiedProportionalValve (3.2)."""

    def build(self, p):
        cylinder, load, supply = self.components(p)
        valve = UnifiedProportionalValve.symmetric(p["valve.flow_coefficient"], p["valve.spool_stroke"],
                                                   self.lap(p), p["valve.transition_pressure"])
        return ValveCylinderSystem(valve, cylinder, load, supply, OpenLoop(self.signal(p)),
                                   initial_position=self.initial_position(p))


@register_model("ch3_simplified")
class Ch3SimplifiedModel(_Ch3Family):
    """Simplified model: IncompressibleSystem + PiecewiseLinearValve (3.3)."""

    def build(self, p):
        cylinder, load, supply = self.components(p)
        lap = self.lap(p)
        valve = PiecewiseLinearValve(p["valve.flow_coefficient"], p["valve.spool_stroke"], lap, lap)
        return IncompressibleSystem(valve, cylinder, load, supply, OpenLoop(self.signal(p)),
                                    initial_position=self.initial_position(p))
