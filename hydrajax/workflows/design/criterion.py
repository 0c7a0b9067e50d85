"""The design criterion: the Fisher information of the parameters of interest after the
nuisance parameters are profiled out (a Schur complement), for any simulate-and-observe
function, and its optimisation over the excitation's parameters.

With the record's predictions y(θ) normalised by the noise (each entry over its
standard deviation, so that the noise is white with unit variance) and
J = ∂y/∂θ = [J_e, J_n] (the parameters of interest first, then the nuisance
ones), the Fisher information is F = JᵀJ and the information on θ_e when θ_n
is estimated with it is the Schur complement

    S = F_ee − F_en F_nn⁻¹ F_ne = J_eᵀ (I − P_n) J_e,

P_n the projection onto the columns of J_n. Its inverse is the covariance of
θ_e in a joint least-squares fit (Cramér–Rao), so sqrt((S⁻¹)_kk) is the
standard error of parameter k with every other parameter estimated too. The
criterion is D-optimality, log det S / n_e (n_e = number of parameters of
interest): it grows with every parameter's information and falls when two
columns of J_e (after projection) are nearly parallel — the collinearity that
makes two effects fit alike — because det S = Π S_kk × det(correlation).

J comes from ``jax.jacfwd`` of the observe function (forward mode: n_e + n_n
tangents through one simulation). The gradient of the criterion with respect to
the excitation's parameters comes from optimistix (:func:`optimise`):
``autodiff_mode="fwd"`` (a second ``jacfwd``, nested) or ``"bwd"`` (reverse
mode through the Jacobian; needs a reverse-differentiable simulation, e.g. the
fixed-step RK4 of :mod:`hydrajax.kernel.fixed_step`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..._checks import ParameterError

#: Ridge added to the unit-diagonal nuisance Gram matrix before it is inverted
#: (relative: the columns of J_n are normalised first). It keeps S finite when two
#: nuisance parameters are (nearly) confounded on a record; it changes S by about
#: this fraction of the information the nuisances could absorb.
NUISANCE_RIDGE = 1e-10


def schur_information(jac, n_interest: int):
    """S = J_eᵀ (I − P_n) J_e [1/unit_e²] for ``jac`` = [J_e, J_n] of shape (m, p),
    the first ``n_interest`` columns of interest. With no nuisance column, S = J_eᵀJ_e."""
    jac = jnp.asarray(jac)
    if jac.ndim != 2 or not 1 <= n_interest <= jac.shape[1]:
        raise ParameterError(f"schur_information(n_interest={n_interest}): expected a Jacobian "
                             f"of shape (m, p) with 1 <= n_interest <= p, got {jac.shape}")
    je, jn = jac[:, :n_interest], jac[:, n_interest:]
    fee = je.T @ je
    if jn.shape[1] == 0:
        return fee
    norm = jnp.sqrt(jnp.sum(jn * jn, axis=0))
    norm = jnp.where(norm > 0, norm, 1.0)
    jn = jn / norm[None, :]
    fnn = jn.T @ jn + NUISANCE_RIDGE * jnp.eye(jn.shape[1])
    fne = jn.T @ je
    chol = jax.scipy.linalg.cho_factor(fnn)
    s = fee - fne.T @ jax.scipy.linalg.cho_solve(chol, fne)
    return 0.5 * (s + s.T)


def d_criterion(s):
    """log det S / n_e: D-optimality per parameter of interest (larger is better)."""
    sign, logdet = jnp.linalg.slogdet(s)
    return jnp.where(sign > 0, logdet, -jnp.inf) / s.shape[0]


def standard_errors(s) -> np.ndarray:
    """sqrt(diag S⁻¹): each parameter's standard error with all estimated jointly."""
    s = np.asarray(s, float)
    try:
        cov = np.linalg.inv(s)
    except np.linalg.LinAlgError:
        return np.full(s.shape[0], np.inf)
    d = np.diag(cov)
    return np.where(d > 0, np.sqrt(np.abs(d)), np.inf)


def correlations(s) -> np.ndarray:
    """The correlation matrix of the joint estimate (from S⁻¹)."""
    s = np.asarray(s, float)
    try:
        cov = np.linalg.inv(s)
    except np.linalg.LinAlgError:
        return np.full(s.shape, np.nan)
    d = np.sqrt(np.abs(np.diag(cov)))
    return cov / np.outer(d, d)


def information(observe: Callable, excitation, theta0, n_interest: int):
    """(S, aux): the Schur-complement information of ``observe`` at ``theta0``.

    ``observe(excitation, theta) -> (y, aux)``: y the noise-normalised predicted
    record, shape (m,) [1]; aux anything the limits need (e.g. the predicted states).
    ``theta0``: shape (p,), the parameters of interest first."""
    jac, aux = jax.jacfwd(lambda th: observe(excitation, th), has_aux=True)(
        jnp.asarray(theta0, float))
    return schur_information(jac, n_interest), aux


#: :func:`information`, compiled (``observe`` a pytree or a hashable function).
information_jit = eqx.filter_jit(information)


def objective(observe: Callable, theta0, n_interest: int, to_excitation: Callable,
              penalty: Callable | None = None):
    """x -> (−criterion + penalty, (criterion, penalty)) over the excitation's parameters x.

    ``to_excitation(x)``: the excitation (what ``observe`` takes) of the parameter
    vector x; ``penalty(x, excitation, aux) -> scalar >= 0``: the limits."""

    def fn(x, args=None):
        exc = to_excitation(x)
        s, aux = information(observe, exc, theta0, n_interest)
        c = d_criterion(s)
        p = jnp.zeros(()) if penalty is None else penalty(x, exc, aux)
        return -c + p, (c, p)

    return eqx.filter_jit(fn)


@dataclasses.dataclass(frozen=True)
class OptimiserResult:
    """What :func:`optimise` returns.

    Attributes:
        x: the final parameters.
        value: the objective there (−criterion + penalty).
        criterion, penalty: its parts.
        result: optimistix's outcome (``"successful"``, ``"max_steps_reached"`` …).
        steps: optimiser steps taken.
    """

    x: np.ndarray
    value: float
    criterion: float
    penalty: float
    result: str
    steps: int


def _result_name(result) -> str:
    for name in ("successful", "max_steps_reached", "nonlinear_divergence",
                 "nonlinear_max_steps_reached", "singular", "breakdown", "stagnation"):
        member = getattr(optx.RESULTS, name, None)
        if member is not None and bool(result == member):
            return name
    return "failed"


def optimise(fn: Callable, x0, *, rtol: float, atol: float, max_steps: int,
             autodiff_mode: str = "fwd") -> OptimiserResult:
    """Minimise ``fn`` (as from :func:`objective`) from ``x0`` with ``optx.BFGS``.

    Args:
        rtol, atol: BFGS tolerances on the objective and the parameters [1] (stated,
            no defaults).
        max_steps: optimiser step budget (>= 1).
        autodiff_mode: ``"fwd"`` (forward mode, a nested ``jacfwd``) or ``"bwd"``
            (reverse mode) for the objective's gradient.

    Never raises on a failed optimisation (``throw=False``): ``result`` says how it
    ended, and ``x`` is the last iterate."""
    if autodiff_mode not in ("fwd", "bwd"):
        raise ParameterError(f"optimise(autodiff_mode={autodiff_mode!r}): expected 'fwd' or 'bwd'")
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ParameterError(f"optimise(max_steps={max_steps!r}): expected an integer >= 1")
    for name, v in (("rtol", rtol), ("atol", atol)):
        if not v > 0:
            raise ParameterError(f"optimise({name}={v!r}): expected a number > 0")
    solver = optx.BFGS(rtol=rtol, atol=atol)
    sol = optx.minimise(fn, solver, jnp.asarray(x0, float), has_aux=True, max_steps=max_steps,
                        throw=False, options={"autodiff_mode": autodiff_mode})
    x = np.asarray(sol.value)
    value, (c, p) = fn(jnp.asarray(x))
    return OptimiserResult(x, float(value), float(c), float(p), _result_name(sol.result),
                           int(sol.stats["num_steps"]))
