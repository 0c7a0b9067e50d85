"""The grey-box actuator model as a fit target: parameters, candidate effects, simulation.

Parameters are the fields of
:class:`hydrajax.systems.actuator_benchmark.ActuatorBenchmarkSystem`; the
baseline fits ω, ζ, G, u_0, p_0, p_s, and each candidate effect adds one field
that is exactly off at 0 (:data:`EFFECTS`). The output is simulated from rest
at the first sample with :func:`hydrajax.kernel.fixed_step.simulate_fixed_step`
(RK4, ``substeps`` steps per sample).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ...kernel.fixed_step import simulate_fixed_step
from ...systems.actuator_benchmark import ActuatorBenchmarkSystem
from ..fitting import FitParameter


@dataclasses.dataclass(frozen=True)
class Effect:
    """A candidate effect: one field of the system, off at 0.

    Attributes:
        name: the effect's name (interface).
        field: the system field it sets.
        lower, upper: bounds of the fitted value [unit] (lower = 0 for a one-sided effect).
        start: starting value of a refit [unit], strictly inside the bounds.
        unit: unit of the value.
        description: what it models.
    """

    name: str
    field: str
    lower: float
    upper: float
    start: float
    unit: str
    description: str

    @property
    def one_sided(self) -> bool:
        """Off lies on the lower bound (the value can only grow from 0)."""
        return self.lower == 0.0

    def parameter(self, prefix: str = "") -> FitParameter:
        return FitParameter(self.name, prefix + self.field, self.lower, self.upper, "linear",
                            self.unit, typical=max(abs(self.lower), abs(self.upper)))


#: The candidate effects, in report order.
EFFECTS = {e.name: e for e in (
    Effect("input_delay", "input_delay", 0.0, 12.0, 1.0, "sample",
           "transport delay or spool lag between the input and the valve opening"),
    Effect("valve_lap", "valve_lap", -0.5, 0.5, 0.0, "input unit",
           "overlap (deadzone) or underlap of the valve lands around null"),
    Effect("flow_asymmetry", "flow_asymmetry", -0.9, 0.9, 0.0, "1",
           "different flow gain for openings of the two signs"),
    Effect("coulomb_friction", "coulomb_friction", 0.0, 3.0, 0.05, "output unit",
           "Coulomb friction of the load, μ sgn(ẋ) (smoothed)"),
    Effect("load_stiffness", "load_stiffness", -0.5, 0.5, 0.0, "1/sample",
           "spring or gravity stiffness of the load"),
    Effect("chamber_leakage", "chamber_leakage", 0.0, 5.0, 0.05, "1",
           "leakage from the chamber proportional to pressure"),
    Effect("air_stiffness", "air_stiffness", -5.0, 5.0, 0.0, "1",
           "pressure-dependent oil stiffness (entrained air)"),
)}

BASELINE_FIELDS = ("natural_frequency", "damping_ratio", "input_gain", "input_offset",
                   "output_offset", "supply_pressure")


def baseline_parameters(prefix: str = "") -> list[FitParameter]:
    """ω (log), ζ (log), G, u_0, p_0 (linear) and p_s (log), with wide bounds."""
    return [
        FitParameter("natural_frequency", prefix + "natural_frequency", 0.01, 1.5, "log",
                     "rad/sample"),
        FitParameter("damping_ratio", prefix + "damping_ratio", 1e-3, 5.0, "log", "1"),
        FitParameter("input_gain", prefix + "input_gain", -100.0, 100.0, "linear",
                     "output unit/input unit", typical=10.0),
        FitParameter("input_offset", prefix + "input_offset", -5.0, 5.0, "linear",
                     "input unit", typical=1.0),
        FitParameter("output_offset", prefix + "output_offset", -20.0, 20.0, "linear",
                     "output unit", typical=1.0),
        FitParameter("supply_pressure", prefix + "supply_pressure", 0.5, 1e4, "log",
                     "output unit"),
    ]


def parameter_values(system: ActuatorBenchmarkSystem) -> dict[str, float]:
    """All physical fields of ``system`` as floats (the model file's [parameters])."""
    names = BASELINE_FIELDS + tuple(e.field for e in EFFECTS.values()) + (
        "sign_width", "velocity_width", "minimum_root")
    return {n: float(np.asarray(getattr(system, n))) for n in names}


def build_system(u, times, values: dict) -> ActuatorBenchmarkSystem:
    """The system for input samples ``u`` at ``times`` [samples] with field ``values``
    (stored as arrays, so that new values reuse compiled simulations)."""
    values = {e.field: 0.0 for e in EFFECTS.values()} | dict(values)  # one pytree layout
    return ActuatorBenchmarkSystem.from_samples(
        u, times, **{k: jnp.asarray(v, float) for k, v in values.items()})


class SampledOutput(eqx.Module):
    """Channel prediction: p at the save times from a fixed-step simulation.

    Attributes:
        substeps: RK4 steps per sample (static).
    """

    substeps: int = eqx.field(static=True)

    def __call__(self, system, ts):
        return simulate_fixed_step(system, ts, self.substeps).states[:, 2]


def simulate_output(system: ActuatorBenchmarkSystem, times, substeps: int) -> np.ndarray:
    """p [output unit] at ``times`` [samples] (free simulation from rest)."""
    return np.asarray(simulate_fixed_step(system, jnp.asarray(times, float), substeps)
                      .states[:, 2])


class EffectSlot(eqx.Module):
    """A system plus one generic effect strength s ∈ (−1, 1), for refitting every
    candidate in one compiled, vmapped call.

    The channel inputs carry, per candidate, a one-hot ``direction`` over
    :data:`EFFECTS` and the candidate's bounds (lo, hi); the effect's value is
    lo + (hi − lo)(s + 1)/2, added to its field.

    Attributes:
        system: the current model.
        strength: s [-].
    """

    system: ActuatorBenchmarkSystem
    strength: float = 0.0

    def with_effect(self, direction, lo, hi):
        value = lo + (hi - lo) * (self.strength + 1.0) / 2.0
        fields = [e.field for e in EFFECTS.values()]
        current = tuple(jnp.asarray(getattr(self.system, f), float) for f in fields)
        new = tuple(c + direction[i] * value for i, c in enumerate(current))
        return eqx.tree_at(lambda s: tuple(getattr(s, f) for f in fields), self.system, new)


class SlotOutput(eqx.Module):
    """Prediction for an :class:`EffectSlot`: inputs (ts, direction, lo, hi)."""

    substeps: int = eqx.field(static=True)

    def __call__(self, model: EffectSlot, inputs):
        ts, direction, lo, hi = inputs
        return simulate_fixed_step(model.with_effect(direction, lo, hi), ts,
                                   self.substeps).states[:, 2]


def strength_for(effect: Effect, value: float) -> float:
    """s for an effect value (inverse of lo + (hi − lo)(s + 1)/2)."""
    return 2.0 * (value - effect.lower) / (effect.upper - effect.lower) - 1.0
