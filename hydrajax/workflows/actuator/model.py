"""The grey-box actuator model as a fit target: parameters, candidate effects, simulation.

Parameters are the fields of
:class:`hydrajax.systems.actuator_benchmark.ActuatorBenchmarkSystem`; the
baseline fits ω, ζ, G, u_0, p_0, p_s, and each candidate effect adds its
fields: a strength that is exactly off at 0 and, for the compliant load, the
shape of its mode (:data:`EFFECTS`, effect-search
:class:`~hydrajax.workflows.effect_search.Effect` s). The output is simulated from rest
at the first sample with :func:`hydrajax.kernel.fixed_step.simulate_fixed_step`
(RK4, ``substeps`` steps per sample).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ...kernel.fixed_step import simulate_fixed_step
from ...systems.actuator_benchmark import EFFECT_FIELDS, ActuatorBenchmarkSystem
from ..effect_search import Effect, EffectParameter
from ..fitting import FitParameter


def _parameter(symbol, field, lower, upper, start, unit, score=True):
    """A field of the system, off at 0 (scale: the widest bound); ``score``: a strength."""
    return EffectParameter(symbol, field, 0.0, lower, upper, max(abs(lower), abs(upper)),
                           unit, start, score)


def _effect(name, symbol, lower, upper, start, unit, description):
    """A candidate: one field of the system of its own name, exactly off at 0."""
    return Effect(name, description, (_parameter(symbol, name, lower, upper, start, unit),))


#: The candidate effects, in report order: each sets the system field of its name.
EFFECTS = {e.name: e for e in (
    _effect("input_delay", "tau_d", 0.0, 12.0, 1.0, "sample",
            "transport delay or spool lag between the input and the valve opening"),
    _effect("valve_lap", "delta", -0.5, 0.5, 0.0, "input unit",
            "overlap (deadzone) or underlap of the valve lands around null"),
    _effect("flow_asymmetry", "a", -0.9, 0.9, 0.0, "1",
            "different flow gain for openings of the two signs"),
    _effect("coulomb_friction", "f_c", 0.0, 3.0, 0.05, "output unit",
            "Coulomb friction of the load, μ sgn(ẋ) (smoothed)"),
    _effect("load_stiffness", "kappa", -0.5, 0.5, 0.0, "1/sample",
            "spring or gravity stiffness of the load"),
    _effect("chamber_leakage", "lambda", 0.0, 5.0, 0.05, "1",
            "leakage from the chamber proportional to pressure"),
    _effect("air_stiffness", "gamma", -5.0, 5.0, 0.0, "1",
            "pressure-dependent oil stiffness (entrained air)"),
    _effect("flow_saturation", "c", 0.0, 4.0, 0.01, "1/output unit**2",
            "the flow into the chamber saturates at 1/√c (supply or valve flow limit)"),
    # the strength φ first (the one the score test and the reports read); the mode's
    # frequency and damping matter only once φ > 0
    Effect("load_compliance",
           "a fraction of the moving mass on a spring and damper: a second mechanical mode",
           (_parameter("phi", "compliant_mass_fraction", 0.0, 0.9, 0.2, "1"),
            _parameter("omega_2", "compliance_frequency", 0.02, 1.5, 0.3, "rad/sample",
                       score=False),
            _parameter("zeta_2", "compliance_damping_ratio", 0.001, 1.0, 0.05, "1",
                       score=False))),
)}


#: The candidates a study tries unless told otherwise: the one-field effects.
#: ``load_compliance`` (a second mechanical mode) is tried only by name: on the
#: benchmark record the search adds it by swapping the roles of the two modes, and
#: the final fit puts φ against its bound and leaves ζ₂ undetermined (docs/fitting.md,
#: "The oscillation after sample 390"), which is not an identification.
DEFAULT_CANDIDATES = tuple(name for name, e in EFFECTS.items() if len(e.parameters) == 1)


def effect_parameters(name: str, prefix: str = "") -> list[FitParameter]:
    """Effect ``name``'s fields as :class:`FitParameter` s at ``prefix`` + the field (the
    fits of the chosen structure): :meth:`EffectParameter.fit_parameter` (named
    ``effect.symbol``), named after the effect alone when it has one field."""
    parameters = EFFECTS[name].parameters
    fitted = [p.fit_parameter(name) for p in parameters]
    return [dataclasses.replace(f, name=name if len(parameters) == 1 else f.name,
                                targets=prefix + p.target) for f, p in zip(fitted, parameters)]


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
    names = BASELINE_FIELDS + EFFECT_FIELDS + ("sign_width", "velocity_width", "minimum_root")
    return {n: float(np.asarray(getattr(system, n))) for n in names}


def build_system(u, times, values: dict) -> ActuatorBenchmarkSystem:
    """The system for input samples ``u`` at ``times`` [samples] with field ``values``
    (stored as arrays, so that new values reuse compiled simulations)."""
    values = dict.fromkeys(EFFECT_FIELDS, 0.0) | dict(values)  # one pytree layout
    return ActuatorBenchmarkSystem.from_samples(
        u, times, **{k: jnp.asarray(v, float) for k, v in values.items()})


class SampledOutput(eqx.Module):
    """Channel prediction: p at the save times from a fixed-step simulation.

    Attributes:
        substeps: RK4 steps per sample (static).
    """

    substeps: int = eqx.field(static=True)

    def __call__(self, system, ts):
        return _output(system, ts, self.substeps)


class ContinuedOutput(eqx.Module):
    """Channel prediction: p at rows [first, n) of a free simulation from rest driven by
    the channel's own input: the model of a window run on past the window's end.

    The channel inputs are (input signal over n samples, the n save times); the
    system's own input is replaced by that signal (every other field kept).

    Attributes:
        substeps: RK4 steps per sample (static).
        first: first row compared with the data (static).
    """

    substeps: int = eqx.field(static=True)
    first: int = eqx.field(static=True)

    def __call__(self, system, inputs):
        signal, ts = inputs
        return _output(eqx.tree_at(lambda s: s.input, system, signal), ts, self.substeps,
                       self.first)


@eqx.filter_jit
def _output(system, ts, substeps: int, first: int = 0):
    """p at the save times ``ts[first:]`` of a free simulation from rest at ``ts[0]``
    (one compiled program per system layout and length, slicing included)."""
    return simulate_fixed_step(system, ts, substeps).states[first:, 2]


def simulate_output(system: ActuatorBenchmarkSystem, times, substeps: int) -> np.ndarray:
    """p [output unit] at ``times`` [samples] (free simulation from rest)."""
    return np.asarray(_output(system, jnp.asarray(times, float), substeps))


class SlotGeometry(eqx.Module):
    """How the K effect slots of :class:`EffectSlots` turn their parameters into effects
    (arrays: inputs of the compiled fit, so that every structure shares one program).

    Slot k adds value_k = offset_k + scale_k (c_k + h_k tanh((u_k − c_k)/h_k)) to the
    field its one-hot ``direction`` row picks from ``EFFECT_FIELDS``: the bounded
    parametrisation of a :class:`~hydrajax.workflows.fitting.FitParameter` written
    out with its numbers as data (:func:`parameter_slot`, :func:`candidate_slot`).
    An empty slot has a zero direction row.

    Attributes:
        direction: (K, len(EFFECT_FIELDS)) one-hot rows [-].
        offset, scale: (K,) [effect unit].
        centre, width: (K,) c_k, h_k > 0 [-].
    """

    direction: jnp.ndarray
    offset: jnp.ndarray
    scale: jnp.ndarray
    centre: jnp.ndarray
    width: jnp.ndarray

    @classmethod
    def of(cls, slots, count: int) -> SlotGeometry:
        """The geometry of ``slots`` ((field, offset, scale, centre, width) tuples, at
        most ``count``), padded with empty slots to ``count``."""
        if len(slots) > count:
            raise ValueError(f"SlotGeometry.of: {len(slots)} slots, only {count} available")
        rows = list(slots) + [(None, 0.0, 0.0, 0.0, 1.0)] * (count - len(slots))
        eye = np.eye(len(EFFECT_FIELDS))
        return cls(jnp.asarray([eye[EFFECT_FIELDS.index(f)] if f else 0 * eye[0]
                                for f, *_ in rows]),
                   *(jnp.asarray([r[k] for r in rows], float) for k in range(1, 5)))

    def values(self, u):
        """The slots' effect values for parameters ``u`` (K,) [effect unit]."""
        return self.offset + self.scale * (
            self.centre + self.width * jnp.tanh((u - self.centre) / self.width))


def parameter_slot(parameter: FitParameter):
    """The slot that fits a system field exactly as ``parameter`` (linear, two bounds)
    does: value = θ_typ (c + h tanh((u − c)/h)) on the same u; (slot, u of a value)."""
    lo, hi = parameter._s_bounds()
    if parameter.scale != "linear" or lo is None or hi is None:
        raise ValueError(f"parameter_slot({parameter.name!r}): needs a linear parameter with "
                         "two bounds")
    (target,) = parameter.targets
    slot = (target, 0.0, parameter.typical_value, (lo + hi) / 2, (hi - lo) / 2)
    return slot, lambda value: float(parameter.u_from_theta(value))


def candidate_slot(p: EffectParameter):
    """The slot of a candidate effect's parameter ``p``: value = lo + (hi − lo)(tanh u + 1)/2
    over its bounds, u = 0 at the middle; (slot, u of a value)."""
    slot = (p.target, (p.lower + p.upper) / 2, (p.upper - p.lower) / 2, 0.0, 1.0)
    return slot, lambda value: float(np.arctanh(2.0 * (value - p.lower) / (p.upper - p.lower)
                                                - 1.0))


class EffectSlots(eqx.Module):
    """A system plus K generic effect slots, for fitting the baseline and every
    candidate structure of the effect search in one compiled program.

    The channel inputs carry the :class:`SlotGeometry` (which effect each slot
    holds, and its bounds); the system holds those effects off (0).

    Attributes:
        system: the current model.
        raw: (K,) the slots' parameters u [-].
    """

    system: ActuatorBenchmarkSystem
    raw: jnp.ndarray

    def with_effects(self, geometry: SlotGeometry) -> ActuatorBenchmarkSystem:
        """The system with every slot's effect added to its field."""
        added = geometry.values(self.raw) @ geometry.direction
        new = tuple(jnp.asarray(getattr(self.system, f), float) + added[i]
                    for i, f in enumerate(EFFECT_FIELDS))
        return eqx.tree_at(lambda s: tuple(getattr(s, f) for f in EFFECT_FIELDS), self.system,
                           new)


class SlotOutput(eqx.Module):
    """Prediction for :class:`EffectSlots`: inputs (ts, :class:`SlotGeometry`)."""

    substeps: int = eqx.field(static=True)

    def __call__(self, model: EffectSlots, inputs):
        ts, geometry = inputs
        return _output(model.with_effects(geometry), ts, self.substeps)
