"""A candidate effect: a model augmentation with parameters and an exact "off" value."""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp

from ..fitting import FitParameter
from ..fitting.parameters import ParameterSet


@dataclasses.dataclass(frozen=True)
class EffectParameter:
    """One parameter of an effect.

    Attributes:
        name: label in reports (e.g. ``"lap"``).
        target: path into the augmented model (e.g. ``"cylinder.leakage_coefficient"``).
        off: the value at which the effect vanishes exactly (strength 0), in ``unit``.
        lower, upper: bounds in ``unit`` (``None`` = unbounded).
        typical: scale of the parameter for the fit and the score test [unit] (> 0).
        unit: unit of the value (SI where the model has units).
        start: starting value of a full refit when no one-step estimate is available.
        score: the parameter is a strength tested by the score test at ``off``
            (``False`` for shape parameters that matter only once the strength is
            non-zero, e.g. the leakage gain k).
        starts: further values [unit] a full refit may start from: before each
            refit the training misfit is evaluated at the usual start (the
            one-step estimate or ``start``) and at each of these, and the fit
            starts from the lowest (:func:`~.refit.refit_with`). For a parameter
            whose misfit is not convex, e.g. a lag: from a start well below the
            true value a fit can slide to the off value while the calibration
            mimics the effect.
    """

    name: str
    target: str
    off: float
    lower: float | None
    upper: float | None
    typical: float
    unit: str
    start: float
    score: bool = True
    starts: tuple[float, ...] = ()

    def fit_parameter(self, prefix: str) -> FitParameter:
        """The parameter as a linearly scaled :class:`FitParameter` named ``prefix.name``."""
        return FitParameter(f"{prefix}.{self.name}", self.target, self.lower, self.upper,
                            "linear", self.unit, self.typical)

    def leaves_through_off(self, value: float) -> bool:
        """``value`` lies beyond the bound that the off value sits on (the wrong side of a
        one-sided parameter, e.g. a negative delay)."""
        return ((self.off == self.lower and value < self.lower)
                or (self.off == self.upper and value > self.upper))

    def refit_start(self, estimate) -> float:
        """The start of a full refit from the score test's one-step estimate.

        An estimate outside the bounds (e.g. a negative time constant) means the
        linearisation around the calibrated baseline does not reach the optimum:
        the refit then starts from ``start`` instead of from the bound, where the
        effect is (nearly) off and, for a lag integrated as a state, the model is
        stiff."""
        lo = -float("inf") if self.lower is None else self.lower
        hi = float("inf") if self.upper is None else self.upper
        if estimate is None or not math.isfinite(estimate) or not lo < estimate < hi:
            return self.clip_start(self.start)
        return self.clip_start(estimate)

    def clip_start(self, value: float) -> float:
        """A refit start strictly inside the bounds."""
        lo = -float("inf") if self.lower is None else self.lower
        hi = float("inf") if self.upper is None else self.upper
        margin = 1e-3 * self.typical
        return float(min(max(value, lo + margin), hi - margin))


@dataclasses.dataclass(frozen=True)
class Effect:
    """A named augmentation.

    Attributes:
        name: the interface name (``"valve_leakage"``, ``"input_delay"`` …).
        description: one line, for reports.
        parameters: the :class:`EffectParameter` tuple.
        refit_variant: optional ``model -> model`` applied before a full refit
            (e.g. the spool lag as a state instead of its first-order expansion).
    """

    name: str
    description: str
    parameters: tuple
    refit_variant: object = None

    def fit_parameters(self) -> list[FitParameter]:
        """One :class:`FitParameter` per parameter, named ``effect.parameter``."""
        return [p.fit_parameter(self.name) for p in self.parameters]

    def switched_off(self, model):
        """``model`` with the effect at its off value (the exact baseline)."""
        return self.with_values(model, [p.off for p in self.parameters])

    def with_values(self, model, values):
        """``model`` with the effect's parameters set to ``values`` (in order)."""
        for p, v in zip(self.parameters, values):
            pset = ParameterSet.resolve(model, [FitParameter(p.name, p.target)])
            model = pset.insert(model, jnp.asarray([v], float))
        return model
