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

from ..fitting import FitParameter, FitSettings, best_fit, fit, fit_many
from ..fitting.parameters import ParameterSet

#: Score test level: an effect is a candidate when P(χ²_q > LM) < this.
SCORE_LEVEL = 1e-3
#: Strong evidence on the Kass–Raftery scale: BIC must fall by more than this.
BIC_STRONG = 10.0


def residual_vector(model, channels):
    return jnp.concatenate([c.residuals(model).ravel() for c in channels])


@eqx.filter_jit
def _score_jacobian(model, base_pset, effect_pset, channels, theta_b, theta_off):
    sb = base_pset.s_from_theta(theta_b)

    def f(s, z):
        m = base_pset.insert(model, base_pset.theta_from_s(s))
        m = effect_pset.insert(m, theta_off + z * jnp.asarray(
            [p.typical_value for p in effect_pset.parameters]))
        return residual_vector(m, channels)

    z0 = jnp.zeros_like(theta_off)
    r = f(sb, z0)
    jb, je = jax.jacfwd(f, argnums=(0, 1))(sb, z0)
    return r, jb, je


def score_tests(model, base_params, effects, channels, n_train):
    """Score statistic of every effect at strength 0 around the calibrated ``model``.

    Returns a list of dicts (one per effect): ``score`` (LM, known noise),
    ``score_scaled`` (LM over the baseline reduced χ²), ``dof``, ``p_value``
    (of the scaled statistic), ``one_step`` (Gauss–Newton estimate of the
    effect's parameters, θ units)."""
    params = [p for e in effects for p in e.parameters if p.score]
    owners = [e.name for e in effects for p in e.parameters if p.score]
    if not params:
        return []
    base_pset = ParameterSet.resolve(model, base_params)
    eff_pset = ParameterSet.resolve(model, [FitParameter(f"{o}.{p.name}", p.target, None, None,
                                                         "linear", p.unit, p.typical)
                                            for o, p in zip(owners, params)])
    theta_b = jnp.asarray(base_pset.read(model))
    theta_off = jnp.asarray([p.off for p in params], float)
    m_off = eff_pset.insert(model, theta_off)
    r, jb, je = (np.asarray(a) for a in _score_jacobian(m_off, base_pset, eff_pset,
                                                        tuple(channels), theta_b, theta_off))
    rss_b = _rss_after_step(r, jb)
    dof_b = max(n_train - jb.shape[1], 1)
    s2 = max(float(r @ r) / dof_b, 1e-300)
    out = []
    for e in effects:
        cols = [i for i, o in enumerate(owners) if o == e.name]
        if not cols:
            continue
        j = np.concatenate([jb, je[:, cols]], axis=1)
        lm = max(rss_b - _rss_after_step(r, j), 0.0)
        step = _gn_step(r, j)[jb.shape[1]:]
        typ = np.asarray([params[i].typical for i in cols])
        q = len(cols)
        out.append({"effect": e.name, "score": lm, "score_scaled": lm / s2, "dof": q,
                    "p_value": chi2_sf(lm / s2, q),
                    "one_step": (np.asarray([params[i].off for i in cols]) + step * typ).tolist(),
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


def calibrate(model, params, channels, settings: FitSettings):
    """Fit ``params`` (the baseline calibration, or baseline + effects)."""
    return fit(model, params, channels, settings)


def refit_with(model, base_params, effect, channels, settings, start=None, prior=None):
    """Full refit of ``base_params`` plus ``effect``'s parameters from ``start`` (θ of the effect).

    With ``prior`` (θ of ``base_params`` before calibration, e.g. the rig's
    nominal values) two starts are solved in one vmapped call — from the
    calibrated baseline and from the prior — and the better fit is kept: a
    baseline calibrated without the effect may have absorbed it into distorted
    values from which the refit cannot escape."""
    # one_step only covers the score parameters: fill the rest with their start
    it = iter(start if start is not None else [])
    values = [p.refit_start(next(it, None)) if p.score else p.clip_start(p.start)
              for p in effect.parameters]
    m = effect.with_values(model, values)
    if effect.refit_variant is not None:
        m = effect.refit_variant(m)
    params = list(base_params) + effect.fit_parameters()
    pset = ParameterSet.resolve(m, params)
    # a calibrated value may sit on its bound (e.g. a damping driven to its lower
    # bound to mimic a deadzone); a start must lie strictly inside
    a = strictly_inside(pset, pset.read(m))
    if prior is None:
        return fit(m, pset, channels, settings, initial=a)
    b = a.copy()
    b[:len(prior)] = prior
    b = strictly_inside(pset, b)
    return best_fit(fit_many(m, pset, channels, settings, starts=np.stack([a, b])))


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
