"""Score (Lagrange-multiplier) tests of candidate effects at strength 0.

With r the weighted residuals of the current model and J = [J_b, J_e] their
Jacobian with respect to the free parameters b (scaled) and an effect's
strengths e (θ/θ_typ) at the off value (forward-mode autodiff),

    LM_e = rᵀ P r − rᵀ P_b r,

the reduction in Σr² achieved by one Gauss–Newton step in (b, e) over one in b
alone (P, P_b: orthogonal projectors on the columns of [J_b, J_e] and of J_b).
At the optimum of b, J_bᵀ r = 0 and LM_e = gᵀ I_ee·b⁻¹ g with g = J_eᵀ r and
I_ee·b = J_eᵀ(I − P_b)J_e the information of e given b; away from it the
projection keeps only what e adds to a step in b. For a model linear in its
parameters LM_e is exactly the fall of Σr² when e is added and everything
refitted. With known noise LM_e ~ χ²(q_e) under "no effect"; it is reported
divided by the current reduced χ² Σr²/(n − p_b) (``score_scaled``), which is
the noise-estimated statistic and keeps the test honest when another effect
inflates the residuals.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.special import gammaincc

from ..fitting.parameters import ParameterSet

#: Score test level: an effect is significant when P(χ²_q > LM) < this.
SCORE_LEVEL = 1e-3


def residual_vector(model, channels):
    """The weighted residuals of every channel, concatenated."""
    return jnp.concatenate([c.residuals(model).ravel() for c in channels])


@eqx.filter_jit
def weighted_misfit(model, channels):
    """Σ r² of :func:`residual_vector` (``inf`` where any residual is not finite):
    one compiled program per model structure, whatever the parameter values."""
    r = residual_vector(model, channels)
    return jnp.where(jnp.all(jnp.isfinite(r)), jnp.sum(r * r), jnp.inf)


def full_parameters(base_params, library):
    """The parameter set of a search: the baseline's, then every effect's in the library.

    A search tracks which of them are free (the baseline's and those of the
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
    """Weighted residuals r, their Jacobian with respect to s (scaled θ) and s at ``theta``."""
    def f(s):
        r = residual_vector(pset.insert(model, pset.theta_from_s(s)), channels)
        return r, r

    s = pset.s_from_theta(theta)
    jac, r = jax.jacfwd(f, has_aux=True)(s)
    return r, jac, s


@eqx.filter_jit
def _theta_from_s(pset, s):
    return pset.theta_from_s(s)


def score_tests(model, pset: ParameterSet, free, effects, channels, n_train, *,
                one_sided=False, fit=None):
    """Score statistic of every effect at strength 0 around the current ``model``.

    ``pset`` holds the baseline and the effects' parameters (:func:`full_parameters`),
    ``free`` marks the ones fitted so far; each effect in ``effects`` must be off
    (held at its off value) in ``model``. ``n_train`` counts the residuals that
    carry weight (held-out rows have weight 0 and add nothing).

    With ``one_sided``, an effect whose one-step estimate leaves the range
    through the bound its off value sits on (a delay or a friction that could
    only explain the residuals by being negative) scores 0 (p = 1).

    Returns a list of dicts (one per effect with a score parameter): ``score``
    (LM, known noise), ``score_scaled`` (LM over the current reduced χ²),
    ``dof``, ``p_value`` (of the scaled statistic), ``one_step`` (Gauss–Newton
    estimate of the effect's score parameters, θ units) and
    ``reduced_chi2_baseline``.

    ``fit``: the :class:`~hydrajax.workflows.fitting.FitResult` that gave ``model``
    (fitted to ``channels`` with the parameters of ``pset``, diagnostics on): its
    residuals and :attr:`~hydrajax.workflows.fitting.FitResult.set_jacobian` are
    those differentiated here, so none is computed again."""
    free = np.asarray(free, bool)
    theta = pset.read(model)
    jac = None if fit is None else np.asarray(fit.set_jacobian)
    if jac is not None and jac.shape[-1] == len(pset) and np.all(np.isfinite(jac)):
        r = np.asarray(fit.residuals)
        s_now = np.asarray(pset.s_from_theta(jnp.asarray(theta)))
    else:
        r, jac, s_now = (np.asarray(a) for a in _jacobian(model, pset, tuple(channels),
                                                           jnp.asarray(theta)))
    jb = jac[:, free]
    rss_b = _rss_after_step(r, jb)
    dof_b = max(n_train - jb.shape[1], 1)
    s2 = max(float(r @ r) / dof_b, 1e-300)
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
        one = np.asarray(_theta_from_s(pset, jnp.asarray(s_new)))[cols]
        tested = [p for p in e.parameters if p.score]
        if one_sided and any(p.leaves_through_off(v) for p, v in zip(tested, one)):
            lm = 0.0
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
