"""Score tests, refits and the choice of an effect: the model-agnostic part of the diagnosis.

Works on any model pytree with data :class:`~hydrajax.workflows.fitting.Channel`\\ s
whose ``weight`` is 1 on the training rows and 0 on the held-out rows (``masks``
give the held-out rows explicitly).

Score (Lagrange-multiplier) test of effect e at strength 0: with r the
weighted residuals of the calibrated baseline and J = [J_b, J_e] their
Jacobian with respect to the baseline parameters (scaled) and the effect's
strengths (θ/θ_typ) at the off value (forward-mode autodiff),

    LM_e = rᵀ P r − rᵀ P_b r,

the reduction in Σr² achieved by one Gauss–Newton step in (b, e) over one in b
alone (P, P_b: orthogonal projectors on the columns of [J_b, J_e] and of J_b).
At the baseline optimum J_bᵀ r = 0 and LM_e = gᵀ I_ee·b⁻¹ g with g = J_eᵀ r and
I_ee·b the Fisher information of e given b. With known noise LM_e ~ χ²(q_e)
under "no effect"; it is reported divided by the baseline's reduced χ²
(``score_scaled``), which keeps the test honest when another effect inflates
the residuals.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import gammaincc

from ..fitting import fit
from ..fitting.parameters import ParameterSet

#: Score test level: an effect is a candidate when P(χ²_q > LM) < this.
SCORE_LEVEL = 1e-3
#: Strong evidence on the Kass–Raftery scale: BIC must fall by more than this.
BIC_STRONG = 10.0


def residual_vector(model, channels):
    return jnp.concatenate([c.residuals(model).ravel() for c in channels])


def full_parameters(base_params, library):
    """The parameter set of a diagnosis: the baseline's, then every effect's in the library.

    A diagnosis tracks which of them are free (the baseline's and those of the
    effects added so far; the others are held at their off value in the model).
    The score test differentiates with respect to all of them in one pass, with
    one compiled program per model structure whichever candidates are tested;
    each fit adjusts only the free ones and those of the candidate refitted
    (:func:`free_parameters`)."""
    return list(base_params) + [p for e in library for p in e.fit_parameters()]


def free_parameters(pset: ParameterSet, free) -> list:
    """The :class:`FitParameter` list of the ``free`` entries of ``pset``, in order."""
    return [p for p, f in zip(pset.parameters, np.asarray(free, bool)) if f]


def effect_columns(pset: ParameterSet, effect, score_only=False) -> list[int]:
    """Indices of ``effect``'s parameters in ``pset`` (only the score-tested ones)."""
    return [pset.names.index(f"{effect.name}.{p.name}") for p in effect.parameters
            if p.score or not score_only]


@eqx.filter_jit
def _jacobian(model, pset, channels, theta):
    """Weighted residuals r and their Jacobian with respect to s (scaled θ) at ``theta``."""
    def f(s):
        r = residual_vector(pset.insert(model, pset.theta_from_s(s)), channels)
        return r, r

    jac, r = jax.jacfwd(f, has_aux=True)(pset.s_from_theta(theta))
    return r, jac


def score_tests(model, pset: ParameterSet, free, effects, channels, n_train):
    """Score statistic of every effect at strength 0 around the calibrated ``model``.

    ``pset`` holds the baseline and the effects' parameters (:func:`full_parameters`),
    ``free`` marks the ones fitted so far; each effect in ``effects`` must be off
    (held at its off value) in ``model``.

    Returns a list of dicts (one per effect with a score parameter): ``score``
    (LM, known noise), ``score_scaled`` (LM over the baseline reduced χ²),
    ``dof``, ``p_value`` (of the scaled statistic), ``one_step`` (Gauss–Newton
    estimate of the effect's score parameters, θ units)."""
    free = np.asarray(free, bool)
    theta = pset.read(model)
    r, jac = (np.asarray(a) for a in _jacobian(model, pset, tuple(channels), jnp.asarray(theta)))
    jb = jac[:, free]
    rss_b = _rss_after_step(r, jb)
    dof_b = max(n_train - jb.shape[1], 1)
    s2 = max(float(r @ r) / dof_b, 1e-300)
    s_now = np.asarray(pset.s_from_theta(jnp.asarray(theta)))
    out = []
    for e in effects:
        cols = effect_columns(pset, e, score_only=True)
        if not cols:
            continue
        if np.any(free[cols]):
            raise ValueError(f"score_tests: effect {e.name!r} is already free in the model")
        j = np.concatenate([jb, jac[:, cols]], axis=1)
        lm = max(rss_b - _rss_after_step(r, j), 0.0)
        step = _gn_step(r, j)[jb.shape[1]:]
        s_new = s_now.copy()
        s_new[cols] += step
        one = np.asarray(pset.theta_from_s(jnp.asarray(s_new)))[cols]
        q = len(cols)
        out.append({"effect": e.name, "score": lm, "score_scaled": lm / s2, "dof": q,
                    "p_value": chi2_sf(lm / s2, q), "one_step": one.tolist(),
                    "reduced_chi2_baseline": s2})
    return out


def chi2_sf(x, dof):
    """P(χ²_dof > x) = Q(dof/2, x/2) (regularised upper incomplete gamma)."""
    return float(gammaincc(dof / 2.0, max(float(x), 0.0) / 2.0))


def _gn_step(r, j):
    norms = np.sqrt(np.sum(j * j, axis=0))
    norms = np.where(norms > 0, norms, 1.0)
    sol, *_ = np.linalg.lstsq(j / norms, -r, rcond=1e-12)
    return sol / norms


def _rss_after_step(r, j):
    d = _gn_step(r, j)
    res = r + j @ d
    return float(res @ res)


@dataclasses.dataclass
class Evaluation:
    """χ² and normalised rms of a model on the training and held-out rows."""

    chi2_train: float
    chi2_heldout: float
    n_train: int
    n_heldout: int
    gap_train: float
    gap_heldout: float
    channel_gap_heldout: dict


def evaluate(model, channels, masks) -> Evaluation:
    """Noise-normalised misfit: gap = √(mean((prediction − observed)/σ)²) per segment.

    A gap of 1 is the noise floor (residuals as large as the stated noise).
    A two-dimensional channel whose name lists its columns separated by commas
    (``"x_p,P_1,P_2"``) is reported per column."""
    chi_t = chi_h = 0.0
    n_t = n_h = 0
    per = {}
    for c, held in zip(channels, masks):
        z = np.asarray(c.raw_residuals(model) / c.sigma)
        z = np.where(np.isfinite(z), z, 1e6)
        held = np.broadcast_to(np.asarray(held, bool), z.shape)
        chi_t += float(np.sum(z[~held] ** 2))
        chi_h += float(np.sum(z[held] ** 2))
        n_t += int(np.sum(~held))
        n_h += int(np.sum(held))
        if z.ndim == 2 and getattr(c, "unit", "") and "," in c.name:
            names = c.name.split(",")
            for k, nm in enumerate(names):
                hk = held[:, k]
                per[nm] = float(np.sqrt(np.mean(z[hk, k] ** 2))) if np.any(hk) else float("nan")
        else:
            per[c.name] = float(np.sqrt(np.mean(z[held] ** 2))) if np.any(held) else float("nan")
    return Evaluation(chi_t, chi_h, n_t, n_h, math.sqrt(chi_t / max(n_t, 1)),
                      math.sqrt(chi_h / max(n_h, 1)), per)


def bic(chi2, n_params, n):
    """Bayesian information criterion with known noise: χ² + p ln n."""
    return chi2 + n_params * math.log(max(n, 2))


def refit_with(model, pset: ParameterSet, free, effect, channels, settings, start=None,
               prior=None):
    """Full refit of the ``free`` parameters plus ``effect``'s from ``start`` (θ of the
    effect's score parameters; others from their ``start``).

    With ``prior`` (θ of the first ``len(prior)`` parameters before calibration,
    e.g. the rig's nominal values) a second fit starts from there and the better
    converged one is kept: a baseline calibrated without the effect may have
    absorbed it into distorted values from which the refit cannot escape. The two
    fits share one compiled program (one per free subset, so per candidate)."""
    # one_step only covers the score parameters: fill the rest with their start
    it = iter(start if start is not None else [])
    values = [p.refit_start(next(it, None)) if p.score else p.clip_start(p.start)
              for p in effect.parameters]
    m = effect.with_values(model, values)
    if effect.refit_variant is not None:
        m = effect.refit_variant(m)
    free = np.asarray(free, bool).copy()
    free[effect_columns(pset, effect)] = True
    # a calibrated value may sit on its bound (e.g. a damping driven to its lower
    # bound to mimic a deadzone); a start must lie strictly inside
    sub = ParameterSet.resolve(m, free_parameters(pset, free))
    a = strictly_inside(sub, sub.read(m))
    fits = [fit(m, sub, channels, settings, initial=a)]
    if prior is not None:  # the baseline parameters come first in both sets
        b = a.copy()
        b[:len(prior)] = prior
        fits.append(fit(m, sub, channels, settings, initial=strictly_inside(sub, b)))
    return best_of(fits)


def best_of(fits):
    """The converged fit of lowest cost (the lowest cost when none converged)."""
    ok = [f for f in fits if bool(f.converged)] or list(fits)
    return min(ok, key=lambda f: float(f.cost))


#: Relative margin (of a parameter's typical value) by which a start is moved off a bound.
START_MARGIN = 1e-6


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
