"""A candidate effect: a model augmentation with parameters and an exact "off" value."""

from __future__ import annotations

import dataclasses
import math

from ...fitting import FitParameter

KINDS = ("system", "static")


@dataclasses.dataclass(frozen=True)
class EffectParameter:
    """One parameter of an effect.

    Attributes:
        name: label in reports (e.g. ``"lap"``).
        target: path into the augmented model (e.g. ``"cylinder.leakage_coefficient"``).
        off: the value at which the effect vanishes exactly (strength 0), in ``unit``.
        lower, upper: bounds in ``unit`` (``None`` = unbounded).
        typical: scale of the parameter for the fit and the score test [unit] (> 0).
        unit: SI unit.
        start: starting value of a full refit when no one-step estimate is available.
        score: the parameter is a strength tested by the score test at ``off``
            (``False`` for shape parameters that matter only once the strength is
            non-zero, e.g. the leakage gain k).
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

    def fit_parameter(self, prefix: str) -> FitParameter:
        return FitParameter(f"{prefix}.{self.name}", self.target, self.lower, self.upper,
                            "linear", self.unit, self.typical)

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
        name: the interface name (``"valve_leakage"`` …).
        kind: ``"system"`` (valve–cylinder–load time series) or ``"static"`` (bench curves).
        description: one line, for reports.
        parameters: the :class:`EffectParameter` tuple.
        refit_variant: optional ``model -> model`` applied before a full refit
            (e.g. the spool lag as a state instead of its first-order expansion).
    """

    name: str
    kind: str
    description: str
    parameters: tuple
    refit_variant: object = None

    def fit_parameters(self):
        return [p.fit_parameter(self.name) for p in self.parameters]

    def switched_off(self, model):
        """``model`` with the effect at its off value (the exact baseline)."""
        for p in self.parameters:
            model = _set(model, p.target, p.off)
        return model

    def with_values(self, model, values):
        for p, v in zip(self.parameters, values):
            model = _set(model, p.target, v)
        return model


def _set(model, path, value):
    import jax.numpy as jnp

    from ...fitting.parameters import ParameterSet

    pset = ParameterSet.resolve(model, [FitParameter("_", path)])
    return pset.insert(model, jnp.asarray([value], float))


def tree_set(model, path, value):
    """Write ``value`` at ``path`` in an equinox model (helper for variants)."""
    return _set(model, path, value)


__all__ = ["Effect", "EffectParameter", "KINDS", "tree_set"]
