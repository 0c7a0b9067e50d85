"""Full refits of a model with one candidate effect added.

A refit strategy is a callable

    refit(model, pset, free, candidates) -> list[Refit]

with ``candidates`` the ``(effect, score_row)`` pairs of a round (``score_row``
from :func:`~.score.score_tests`, ``None`` for an effect without a score
parameter). :func:`refit_each` fits every candidate on its own (one compiled
program per free subset); a caller can pass its own, e.g. every candidate of a
round in one vmapped least-squares call.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..fitting import FitResult, fit
from ..fitting.parameters import ParameterSet
from .effects import Effect
from .score import effect_columns, weighted_misfit

#: Relative margin (of a parameter's typical value) by which a start is moved off a bound.
START_MARGIN = 1e-6


@dataclasses.dataclass
class Refit:
    """One candidate refitted.

    Attributes:
        effect: the candidate.
        fit: the :class:`FitResult` (converged, steps, estimates for reports).
        model: the refitted model in the search's form (the form ``pset`` reads),
            the effect set to its fitted values.
        set_fit: ``fit`` when it is a fit of the search's parameter set on its
            channels that gave ``model`` (:func:`fit_free`; ``None`` otherwise): the
            next round's score test reads its Jacobian
            (:attr:`~hydrajax.workflows.fitting.FitResult.set_jacobian`).
    """

    effect: Effect
    fit: FitResult
    model: object
    set_fit: FitResult | None = None


def refit_with(model, pset: ParameterSet, free, effect, channels, settings, start=None,
               prior=None):
    """Full refit of the ``free`` parameters plus ``effect``'s from ``start`` (θ of the
    effect's score parameters; others from their ``start``).

    With ``prior`` (θ of the first ``len(prior)`` parameters before calibration,
    e.g. the rig's nominal values) a second fit starts from there and the better
    converged one is kept: a baseline calibrated without the effect may have
    absorbed it into distorted values from which the refit cannot escape.

    An effect parameter with further ``starts``
    (:attr:`~.effects.EffectParameter.starts`) is started, in each fit, from
    whichever of ``start`` and those values gives the lowest weighted misfit at
    that fit's baseline (:func:`_lowest_misfit_start`).

    Every fit adjusts the parameters of the whole ``pset`` with the others held
    (``fit(..., free=...)``): the refits of every candidate, from either start,
    share one compiled program per model structure (the baseline calibration
    too, :func:`fit_free`). The result is restricted to the fitted parameters."""
    # one_step only covers the score parameters: fill the rest with their start
    it = iter(start if start is not None else [])
    values = [p.refit_start(next(it, None)) if p.score else p.clip_start(p.start)
              for p in effect.parameters]
    free = np.asarray(free, bool).copy()
    free[effect_columns(pset, effect)] = True
    starts = [None]
    if prior is not None:  # the baseline parameters come first in the set
        starts.append(np.asarray(prior, float))
    fits = []
    for b in starts:
        best = _lowest_misfit_start(model, pset, effect, values, channels, b)
        fits.append(fit_free(_effect_model(model, effect, best), pset, free, channels,
                             settings, baseline_start=b))
    return best_of(fits)


def _effect_model(model, effect, values):
    m = effect.with_values(model, values)
    return m if effect.refit_variant is None else effect.refit_variant(m)


def _lowest_misfit_start(model, pset, effect, values, channels, baseline_start):
    """``values``, or ``values`` with one parameter moved to one of its
    :attr:`~.effects.EffectParameter.starts`, whichever has the lowest weighted
    training misfit with the baseline at ``baseline_start`` (``None``: as in
    ``model``); ``values`` unchanged when no parameter has further starts (no
    simulation is run then)."""
    options = [list(values)]
    for j, p in enumerate(effect.parameters):
        options += [values[:j] + [p.clip_start(s)] + values[j + 1:] for s in p.starts]
    if len(options) == 1:
        return values
    base = model
    if baseline_start is not None:
        full = ParameterSet.resolve(model, pset.parameters)
        a = full.read(model)
        a[:len(baseline_start)] = baseline_start
        base = full.insert(model, a)
    costs = [float(weighted_misfit(_effect_model(base, effect, v), tuple(channels)))
             for v in options]
    return options[int(np.argmin(costs))]


def fit_free(model, pset: ParameterSet, free, channels, settings, *, baseline_start=None):
    """Fit the ``free`` parameters of ``pset`` in ``model``, the others held at their
    values in ``model``, from the values in ``model`` (the first ones from
    ``baseline_start`` when given). One compiled program per model structure
    serves every ``free`` pattern; the result covers the free parameters only.

    A calibrated value may sit on its bound (e.g. a damping driven to its lower
    bound to mimic a deadzone): a free start is moved strictly inside."""
    free = np.asarray(free, bool)
    full = ParameterSet.resolve(model, pset.parameters)
    a = full.read(model)
    if baseline_start is not None:
        a[:len(baseline_start)] = baseline_start
    a = np.where(free, strictly_inside(full, a), a)
    return fit(model, full, channels, settings, initial=a, free=free).restricted(np.flatnonzero(free))


def refit_each(channels, settings, *, prior=None):
    """Refit strategy: every candidate on its own with :func:`refit_with`, starting from
    the score test's one-step estimate (and from ``prior`` too, when given)."""
    def refit(model, pset, free, candidates):
        out = []
        for effect, row in candidates:
            r = refit_with(model, pset, free, effect, channels, settings,
                           start=None if row is None else row["one_step"], prior=prior)
            out.append(Refit(effect, r, r.model, set_fit=r))
        return out

    return refit


def best_of(fits):
    """The converged fit of lowest cost (the lowest cost when none converged)."""
    ok = [f for f in fits if bool(f.converged)] or list(fits)
    return min(ok, key=lambda f: float(f.cost))


def strictly_inside(pset, theta):
    """``theta`` moved by ``START_MARGIN`` × typical value off any bound it sits on or beyond."""
    theta = np.array(theta, float)
    for j, p in enumerate(pset.parameters):
        margin = START_MARGIN * p.typical_value
        if p.lower is not None:
            theta[..., j] = np.maximum(theta[..., j], p.lower + margin)
        if p.upper is not None:
            theta[..., j] = np.minimum(theta[..., j], p.upper - margin)
    return theta
