"""Least-squares fits with optimistix: estimates, covariance, identifiability, batches.

    result = fit(model, parameters, channels, settings)

minimises ½ Σ r² over the fitted parameters (the weighted residuals of all
channels, see :class:`~hydrajax.workflows.fitting.Channel`) inside ``jit`` with
an optimistix least-squares solver (Levenberg–Marquardt by default) and
``throw=False``: a fit that fails says so in ``result.converged`` /
``result.message`` instead of raising.

At the optimum the Jacobian J of the residuals with respect to the scaled
parameters s (log θ or θ/θ_typ) is formed by forward-mode autodiff. Its
columns are normalised, and its singular value decomposition gives

* the rank: singular values below ``singular_tolerance`` × the largest are
  treated as zero;
* identifiability: a parameter whose unit vector has more than
  ``UNIDENTIFIABLE_SHARE`` of its squared length in the null space is reported by
  name in ``result.unidentifiable`` (its standard error is ``inf``, never NaN);
* the covariance, cov_s = (JᵀJ)⁺ on the identified subspace, mapped to θ with
  dθ/ds and multiplied by the reduced χ² = Σr²/(n − rank) when
  ``covariance="residual"`` (noise level estimated from the misfit) or left as
  is when ``covariance="sigma"`` (channel sigmas are the true noise levels).

Fitted parameters are differentiable with respect to the data and to every
fixed model parameter: optimistix differentiates through the optimum by the
implicit function theorem (``optx.ImplicitAdjoint``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array

from ..._checks import ParameterError, positive
from ...units import unit_suffix
from .parameters import FitParameter, ParameterSet

#: A parameter is unidentifiable when more than this share of its squared unit
#: vector lies in the numerical null space of the normalised Jacobian.
UNIDENTIFIABLE_SHARE = 0.1

SOLVERS = {
    "levenberg_marquardt": optx.LevenbergMarquardt,
    "indirect_levenberg_marquardt": optx.IndirectLevenbergMarquardt,
    "gauss_newton": optx.GaussNewton,
    "dogleg": optx.Dogleg,
    "bfgs": optx.BFGS,
}

COVARIANCES = ("residual", "sigma")


class FitSettings(eqx.Module):
    """How to solve. The tolerances have no defaults.

    Attributes:
        rtol, atol: optimistix convergence tolerances (on the internal, scaled
            parameters and on the cost) [-].
        max_steps: solver step budget (static).
        solver: one of ``levenberg_marquardt`` (default), ``indirect_levenberg_marquardt``,
            ``gauss_newton``, ``dogleg``, ``bfgs`` (static).
        covariance: ``"residual"`` (scale by the reduced χ²) or ``"sigma"`` (static).
        singular_tolerance: relative singular value below which the normalised
            Jacobian is rank deficient [-].
        step_limit: steps after which the solve stops (``None``: ``max_steps``;
            at most ``max_steps``). Unlike ``max_steps`` it is an input of the
            compiled program, not part of it: fits with different limits under
            the same ``max_steps`` share one program (a diagnosis's calibration
            and its shorter refits). Stopping at the limit is stopping at
            ``max_steps``: the same iterates and the same "maximum number of
            steps" result.
    """

    rtol: float
    atol: float
    max_steps: int = eqx.field(static=True)
    solver: str = eqx.field(static=True, default="levenberg_marquardt")
    covariance: str = eqx.field(static=True, default="residual")
    singular_tolerance: float = 1e-8
    step_limit: int | Array | None = None

    def __check_init__(self):
        if self.solver not in SOLVERS:
            raise ParameterError(f"FitSettings(solver={self.solver!r}): unknown solver; "
                                 f"expected one of {sorted(SOLVERS)}")
        if self.covariance not in COVARIANCES:
            raise ParameterError(f"FitSettings(covariance={self.covariance!r}): expected one "
                                 f"of {COVARIANCES}")
        positive("FitSettings", "rtol", self.rtol, "1")
        positive("FitSettings", "atol", self.atol, "1")
        positive("FitSettings", "singular_tolerance", self.singular_tolerance, "1")
        if not (isinstance(self.max_steps, int) and self.max_steps > 0):
            raise ParameterError(f"FitSettings(max_steps={self.max_steps!r}): max_steps must "
                                 "be a positive integer")
        limit = self.step_limit
        if isinstance(limit, int | np.integer) and not 0 < limit <= self.max_steps:
            raise ParameterError(f"FitSettings(step_limit={limit!r}): expected an integer in "
                                 f"1 … max_steps = {self.max_steps}")

    def make_solver(self):
        inner = SOLVERS[self.solver](rtol=self.rtol, atol=self.atol)
        if self.step_limit is None:
            return inner
        return _StepLimit.of(inner, self.step_limit)

    def compiled(self) -> FitSettings:
        """These settings with the step limit as an array (an input of the compiled
        fit: ``max_steps`` when not set), so that fits differing only in it share
        one program."""
        limit = self.max_steps if self.step_limit is None else self.step_limit
        return dataclasses.replace(self, step_limit=jnp.asarray(limit, jnp.int32))


class _StepLimit:
    """``inner``, stopped after ``limit`` steps (an array) as ``max_steps`` would stop it
    (:attr:`FitSettings.step_limit`); one class per kind of solver below, because
    optimistix treats a minimiser (BFGS) given to ``least_squares`` differently."""

    @classmethod
    def of(cls, inner, limit):
        kind = (_StepLimitedMinimiser if isinstance(inner, optx.AbstractMinimiser)
                else _StepLimitedLeastSquares)
        return kind(inner, jnp.asarray(limit), inner.rtol, inner.atol, inner.norm)

    def init(self, fn, y, args, options, f_struct, aux_struct, tags):
        return (self.inner.init(fn, y, args, options, f_struct, aux_struct, tags),
                jnp.asarray(0, jnp.int32))

    def step(self, fn, y, args, options, state, tags):
        inner, k = state
        y, inner, aux = self.inner.step(fn, y, args, options, inner, tags)
        return y, (inner, k + 1), aux

    def terminate(self, fn, y, args, options, state, tags):
        inner, k = state
        done, result = self.inner.terminate(fn, y, args, options, inner, tags)
        at_limit = k >= self.limit
        result = optx.RESULTS.where(done | ~at_limit, result,
                                    optx.RESULTS.nonlinear_max_steps_reached)
        return done | at_limit, result

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        return self.inner.postprocess(fn, y, aux, args, options, state[0], tags, result)


class _StepLimitedLeastSquares(_StepLimit, optx.AbstractLeastSquaresSolver):
    inner: optx.AbstractLeastSquaresSolver
    limit: Array
    rtol: float  # the inner solver's (its terminate decides convergence)
    atol: float
    norm: Callable = eqx.field(static=True)


class _StepLimitedMinimiser(_StepLimit, optx.AbstractMinimiser):
    inner: optx.AbstractMinimiser
    limit: Array
    rtol: float
    atol: float
    norm: Callable = eqx.field(static=True)


class FitResult(eqx.Module):
    """Outcome of a fit (leading batch axes under :func:`fit_many`).

    Attributes:
        names, units: parameter names and SI units (static).
        channel_names: channel names (static).
        channel_units: the channels' SI units, in ``channel_names`` order (static).
        estimates: fitted θ, shape (..., p), in ``units``.
        initial: starting θ, shape (..., p).
        standard_errors: √diag(covariance), ``inf`` for unidentifiable parameters.
        covariance: (..., p, p) in θ units (zero rows/columns for unidentifiable ones).
        correlation: (..., p, p).
        identifiable: (..., p) bool.
        at_bound: (..., p) bool: the estimate sits on a bound.
        singular_values: of the column-normalised Jacobian, descending, (..., p).
        rank: numerical rank of the Jacobian.
        residuals: weighted residuals at the optimum, (..., n).
        set_jacobian: ∂(residuals)/∂s at the optimum, s the scaled θ
            (:meth:`ParameterSet.s_from_theta`), for every parameter of the fit's
            set, held ones included (their columns at the held value), (..., n, p);
            ``restricted`` keeps all of them. NaN without ``diagnostics``. The
            score test of a search reads it instead of differentiating again.
        channel_rms: dict name -> rms of (prediction − observed) in the channel's unit.
        channel_residuals: dict name -> prediction − observed in the channel's unit.
        cost: ½ Σ r².
        reduced_chi2: Σ r² / (n − rank).
        num_residuals: n (static).
        result_code: optimistix result index (int).
        num_steps: solver steps taken.
        converged: the solver reported success.
        model: the model with the estimates inserted.
    """

    names: tuple = eqx.field(static=True)
    units: tuple = eqx.field(static=True)
    channel_names: tuple = eqx.field(static=True)
    channel_units: tuple = eqx.field(static=True)
    estimates: Array
    initial: Array
    standard_errors: Array
    covariance: Array
    correlation: Array
    identifiable: Array
    at_bound: Array
    singular_values: Array
    rank: Array
    residuals: Array
    set_jacobian: Array
    channel_rms: dict
    channel_residuals: dict
    cost: Array
    reduced_chi2: Array
    num_residuals: int = eqx.field(static=True)
    result_code: Array
    num_steps: Array
    converged: Array
    model: object

    # --- presentation (outside jit, one fit at a time) ---------------------------
    @property
    def message(self) -> str:
        """The solver's outcome in words (first fit of a batch: index it first)."""
        code = int(np.asarray(self.result_code).ravel()[0])
        msg = optx.RESULTS._index_to_message[code]
        return "converged" if code == 0 else msg

    @property
    def unidentifiable(self) -> tuple[str, ...]:
        """Names of parameters the data do not determine (single fit)."""
        ident = np.asarray(self.identifiable)
        if ident.ndim != 1:
            raise ValueError("FitResult.unidentifiable: index a single fit of the batch first")
        return tuple(n for n, ok in zip(self.names, ident) if not ok)

    def __getitem__(self, i):
        """One fit of a batch: ``result[i]``."""
        return jax.tree.map(lambda a: a[i] if eqx.is_array(a) and a.ndim > 0 else a, self)

    def restricted(self, indices) -> FitResult:
        """The result for the parameters at ``indices`` alone, in that order: the free
        ones of a fit with a ``free`` mask read as if only they had been fitted. The
        singular values kept are the largest ``len(indices)`` (a held parameter's
        Jacobian column is zero)."""
        idx = np.asarray(indices, int)
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        # NumPy indexing of concrete results: no compiled program per shape and index
        take = (lambda a: a) if isinstance(self.estimates, jax.core.Tracer) else np.asarray
        for name in ("estimates", "initial", "standard_errors", "identifiable", "at_bound"):
            fields[name] = take(fields[name])[..., idx]
        for name in ("covariance", "correlation"):
            fields[name] = take(fields[name])[..., idx, :][..., idx]
        fields["singular_values"] = take(fields["singular_values"])[..., :idx.shape[0]]
        fields["names"] = tuple(self.names[i] for i in idx)
        fields["units"] = tuple(self.units[i] for i in idx)
        return FitResult(**fields)

    def as_dict(self) -> dict:
        """Plain-Python summary (single fit)."""
        est, se = np.asarray(self.estimates), np.asarray(self.standard_errors)
        return {
            "parameters": {n: {"value": float(v), "standard_error": float(s), "unit": u,
                               "identifiable": bool(i), "at_bound": bool(b)}
                           for n, v, s, u, i, b in zip(self.names, est, se, self.units,
                                                       np.asarray(self.identifiable),
                                                       np.asarray(self.at_bound))},
            "correlation": np.asarray(self.correlation).tolist(),
            "converged": bool(self.converged),
            "message": self.message,
            "num_steps": int(self.num_steps),
            "cost": float(self.cost),
            "reduced_chi2": float(self.reduced_chi2),
            "num_residuals": int(self.num_residuals),
            "rank": int(self.rank),
            "unidentifiable": list(self.unidentifiable),
            "channel_rms": {k: float(v) for k, v in self.channel_rms.items()},
            "channel_units": dict(zip(self.channel_names, self.channel_units)),
        }

    def summary(self) -> str:
        """A short human-readable report (single fit)."""
        lines = [f"fit {self.message} after {int(self.num_steps)} steps; "
                 f"n = {self.num_residuals}, rank {int(self.rank)}/{len(self.names)}, "
                 f"reduced chi2 = {float(self.reduced_chi2):.4g}"]
        for n, v, s, u, b in zip(self.names, np.asarray(self.estimates),
                                 np.asarray(self.standard_errors), self.units,
                                 np.asarray(self.at_bound)):
            rel = f" ({100 * s / abs(v):.3g} %)" if np.isfinite(s) and v != 0 else ""
            flag = "  [at bound]" if b else ""
            lines.append(f"  {n:>10s} = {v:.6g} ± {s:.3g}{unit_suffix(u)}{rel}{flag}")
        if self.unidentifiable:
            lines.append("  not identifiable from these data: " + ", ".join(self.unidentifiable))
        units = dict(zip(self.channel_names, self.channel_units))
        for k, v in self.channel_rms.items():
            lines.append(f"  rms misfit {k}: {float(v):.4g}{unit_suffix(units[k])}")
        return "\n".join(lines)


def _residual_vector(pset: ParameterSet, model, channels, theta):
    m = pset.insert(model, theta)
    return jnp.concatenate([c.residuals(m).ravel() for c in channels])


def _held(free, theta0):
    """θ -> θ with the parameters that are not ``free`` held at ``theta0`` (no mask: θ)."""
    if free is None:
        return lambda theta: theta
    return lambda theta: jnp.where(free, theta, theta0)


def _inside(pset: ParameterSet, free, theta):
    """``theta`` with the held entries replaced by a value inside every bound (θ at u = 0),
    so that their u and s stay finite whatever value they are held at."""
    if free is None:
        return theta
    return jnp.where(free, theta, pset.theta_from_u(jnp.zeros_like(theta)))


#: :func:`_inside` as one compiled program (called on concrete starts before a fit).
_inside_jit = eqx.filter_jit(_inside)


def _diagnostics(pset, model, channels, theta, n, settings, free=None):
    s_hat = pset.s_from_theta(_inside(pset, free, theta))
    d = pset.dtheta_ds(theta)

    def f(s):
        # a held entry sits at its value, moved along dθ/ds there: its column is the
        # Jacobian at the held value too (the score test's), and is left out below
        th = pset.theta_from_s(s) if free is None else jnp.where(
            free, pset.theta_from_s(s), theta + d * (s - s_hat))
        m = pset.insert(model, th)
        raw = {c.name: c.raw_residuals(m) for c in channels}
        r = jnp.concatenate([c.weighted(raw[c.name]).ravel() for c in channels])
        return r, (r, raw)

    # r and the raw residuals at theta, same pass
    set_jac, (r, raw) = jax.jacfwd(f, has_aux=True)(s_hat)
    jac = set_jac if free is None else jnp.where(free[None, :], set_jac, 0.0)
    norms = jnp.sqrt(jnp.sum(jac * jac, axis=0))
    safe = jnp.where(norms > 0, norms, 1.0)
    jn = jac / safe[None, :]
    _, sv, vt = jnp.linalg.svd(jn, full_matrices=False)
    smax = jnp.maximum(sv[0], jnp.finfo(float).tiny)
    keep = sv > settings.singular_tolerance * smax
    inv_sv2 = jnp.where(keep, 1.0 / jnp.where(keep, sv, 1.0) ** 2, 0.0)
    v = vt.T
    cov_n = (v * inv_sv2[None, :]) @ vt
    null_share = jnp.sum(jnp.where(keep[None, :], 0.0, v * v), axis=1)
    identifiable = (null_share <= UNIDENTIFIABLE_SHARE) & (norms > 0)
    cov_s = cov_n / (safe[:, None] * safe[None, :])
    cov = cov_s * d[:, None] * d[None, :]
    rank = jnp.sum(keep)
    chi2 = jnp.sum(r * r)
    dof = jnp.maximum(n - rank, 1)
    red = chi2 / dof
    if settings.covariance == "residual":
        cov = cov * red
    cov = jnp.where(identifiable[:, None] & identifiable[None, :], cov, 0.0)
    var = jnp.diag(cov)
    se = jnp.where(identifiable, jnp.sqrt(jnp.maximum(var, 0.0)), jnp.inf)
    sd = jnp.where(identifiable & (var > 0), jnp.sqrt(jnp.maximum(var, 0.0)), 1.0)
    corr = jnp.where(identifiable[:, None] & identifiable[None, :],
                     cov / (sd[:, None] * sd[None, :]), jnp.nan)
    return se, cov, corr, identifiable, sv / smax, rank, red, set_jac, raw


def _fit_core(model, pset: ParameterSet, channels, settings: FitSettings, theta0,
              diagnostics: bool, free=None):
    channels = tuple(channels)
    held = _held(free, theta0)
    u0 = pset.u_from_theta(_inside(pset, free, theta0))

    def fn(u, args):
        model_, channels_ = args
        return _residual_vector(pset, model_, channels_, held(pset.theta_from_u(u)))

    sol = optx.least_squares(fn, settings.make_solver(), u0, args=(model, channels),
                             max_steps=settings.max_steps, throw=False)
    theta = held(pset.theta_from_u(sol.value))
    fitted = pset.insert(model, theta)
    n = int(sum(np.prod(c.observed.shape) for c in channels))
    p = len(pset)
    if diagnostics:  # the residuals come with the Jacobian (one simulation fewer)
        se, cov, corr, ident, sv, rank, red, jac, raw = _diagnostics(
            pset, model, channels, theta, n, settings, free)
    else:
        raw = {c.name: c.raw_residuals(fitted) for c in channels}
    rms = {k: jnp.sqrt(jnp.mean(v * v)) for k, v in raw.items()}
    r = jnp.concatenate([c.weighted(raw[c.name]).ravel() for c in channels])
    if not diagnostics:
        nanp = jnp.full((p,), jnp.nan)
        se, cov, corr = nanp, jnp.full((p, p), jnp.nan), jnp.full((p, p), jnp.nan)
        ident, sv = jnp.ones((p,), bool) if free is None else jnp.asarray(free), nanp
        k = jnp.asarray(p) if free is None else jnp.sum(free)
        rank, red = k, jnp.sum(r * r) / jnp.maximum(n - k, 1)
        jac = jnp.full((n, p), jnp.nan)
    code = sol.result._value
    return FitResult(
        names=pset.names, units=pset.units, channel_names=tuple(c.name for c in channels),
        channel_units=tuple(c.unit for c in channels),
        estimates=theta, initial=jnp.asarray(theta0, float), standard_errors=se,
        covariance=cov, correlation=corr, identifiable=ident,
        at_bound=pset.near_bound(theta), singular_values=sv, rank=rank, residuals=r,
        set_jacobian=jac,
        channel_rms=rms, channel_residuals=raw, cost=0.5 * jnp.sum(r * r), reduced_chi2=red,
        num_residuals=n, result_code=code, num_steps=sol.stats["num_steps"],
        converged=code == 0, model=fitted)


_fit_jit = eqx.filter_jit(_fit_core)


def floats_as_arrays(tree):
    """Python-float leaves as arrays, so that new values do not recompile."""
    return jax.tree.map(lambda v: jnp.asarray(v, float) if isinstance(v, float) else v, tree)


def _prepare(model, parameters, channels, initial, free=None):
    pset = parameters if isinstance(parameters, ParameterSet) else ParameterSet.resolve(
        model, parameters)
    channels = tuple(channels)
    if not channels:
        raise ParameterError("fit: at least one data channel is needed")
    names = [c.name for c in channels]
    if len(set(names)) != len(names):
        raise ParameterError(f"fit: channel names must be unique, got {names}")
    if initial is None:
        theta0 = pset.read(model)
    elif isinstance(initial, dict):
        theta0 = pset.read(model)
        for k, v in initial.items():
            if k not in pset.names:
                raise ParameterError(f"fit: initial value given for unknown parameter {k!r}; "
                                     f"fitted parameters are {list(pset.names)}")
            theta0[pset.names.index(k)] = float(v)
    else:
        theta0 = np.asarray(initial, dtype=float)
        if theta0.shape[-1:] != (len(pset),):
            raise ParameterError(f"fit: initial has shape {theta0.shape}; expected (..., "
                                 f"{len(pset)}) for parameters {list(pset.names)}")
    if free is not None:
        free = np.asarray(free, bool)
        if free.shape[-1:] != (len(pset),):
            raise ParameterError(f"fit: free has shape {free.shape}; expected (..., "
                                 f"{len(pset)}) for parameters {list(pset.names)}")
        # a held parameter may sit anywhere, e.g. an effect held off on its bound
        pset.check_inside(np.asarray(_inside_jit(pset, free, jnp.asarray(theta0))))
        free = jnp.asarray(free)
    else:
        pset.check_inside(theta0)
    return pset, floats_as_arrays(channels), jnp.asarray(theta0), free


def fit(model, parameters: Sequence[FitParameter] | ParameterSet, channels, settings: FitSettings,
        *, initial=None, diagnostics: bool = True, free=None) -> FitResult:
    """Fit ``parameters`` of ``model`` to ``channels`` (one compiled call).

    Args:
        model: any equinox pytree (a valve, a :class:`ValveTestModel`, a system).
        parameters: the :class:`FitParameter` list (or a resolved :class:`ParameterSet`).
        channels: sequence of :class:`Channel`.
        settings: :class:`FitSettings`.
        initial: starting values: ``None`` (read from ``model``), a dict name -> value
            or an array (p,). Must lie strictly inside the bounds.
        diagnostics: compute Jacobian, covariance and identifiability (turn off
            inside ``jax.grad`` of the estimates when only those are needed).
        free: optional bool mask (p,): the parameters fitted; the others are held at
            their initial value (which may lie on or outside a bound) and their
            Jacobian columns are zero (standard error ``inf``, not identifiable). The
            mask is an input of the compiled program: fits of any subset of one
            parameter set share one program (select the free entries of the result
            with :meth:`FitResult.restricted`).

    Returns:
        :class:`FitResult`. Never raises on non-convergence.
    """
    pset, channels, theta0, free = _prepare(model, parameters, channels, initial, free)
    if theta0.ndim != 1 or (free is not None and free.ndim != 1):
        raise ParameterError("fit: initial and free must have shape (p,); use fit_many for "
                             "several starts")
    return _fit_jit(floats_as_arrays(model), pset, channels, settings.compiled(), theta0, diagnostics,
                    free)


@eqx.filter_jit
def _fit_many_jit(model, pset, channels, settings, theta0, diagnostics, batch_starts,
                  batch_channels, strategy, free=None):
    batch_free = free is not None and free.ndim == 2
    if strategy == "vmap":
        in_axes = (0 if batch_starts else None, eqx.if_array(0) if batch_channels else None,
                   0 if batch_free else None)
        return eqx.filter_vmap(
            lambda t, c, f: _fit_core(model, pset, c, settings, t, diagnostics, f),
            in_axes=in_axes)(theta0, channels, free)
    # "sequential": one fit after another inside the compiled program (lax.map), so no
    # lane iterates on after it has converged while the slowest lane finishes
    dynamic, static = eqx.partition(channels, eqx.is_array)

    def solve(x):
        t, d, f = x
        c = eqx.combine(d, static) if batch_channels else channels
        return _fit_core(model, pset, c, settings, t if batch_starts else theta0, diagnostics,
                         f if batch_free else free)

    rest = []  # the non-array part of the result, kept from the map's single trace

    def body(x):
        arrays, static_out = eqx.partition(solve(x), eqx.is_array)
        rest.append(static_out)
        return arrays

    xs = (theta0 if batch_starts else None, dynamic if batch_channels else None,
          free if batch_free else None)
    return eqx.combine(jax.lax.map(body, xs), rest[0])


#: How :func:`fit_many` runs its fits, by backend: on a CPU one after another inside
#: one compiled call (a vmapped Levenberg–Marquardt loop runs every lane until the
#: slowest converges: 14× slower than a loop of :func:`fit` on 256 leakage starts);
#: on an accelerator as one vmapped call.
STRATEGY_BY_BACKEND = {"cpu": "sequential"}


def default_strategy() -> str:
    """The strategy ``fit_many(strategy="auto")`` uses on the default backend."""
    return STRATEGY_BY_BACKEND.get(jax.default_backend(), "vmap")


def fit_many(model, parameters, channels, settings: FitSettings, *, starts=None,
             batched_channels: bool = False, diagnostics: bool = True,
             strategy: str = "auto", free=None) -> FitResult:
    """Many fits in one compiled call.

    Args:
        starts: starting points (b, p) (multi-start), or ``None`` for the model's values.
        batched_channels: ``channels`` are stacked datasets (see
            :func:`stack_channels`), leading axis b; each row is fitted on its own.
        strategy: ``"vmap"`` (all fits as lanes of one vectorised solve),
            ``"sequential"`` (one after another, ``lax.map``) or ``"auto"``
            (:data:`STRATEGY_BY_BACKEND` for the default backend, else ``"vmap"``).
            The estimates agree to rounding either way.
        free: optional bool mask, (p,) for every fit or (b, p) one per fit: the
            parameters fitted, the others held at their start (see :func:`fit`).

    Returns:
        a :class:`FitResult` with a leading batch axis; ``result[i]`` is one fit and
        :func:`best_fit` picks the lowest-cost converged one.
    """
    if starts is None and not batched_channels:
        raise ParameterError("fit_many: give starts (b, p) and/or batched_channels=True")
    if strategy == "auto":
        strategy = default_strategy()
    if strategy not in ("vmap", "sequential"):
        raise ParameterError(f"fit_many: strategy {strategy!r}: expected 'auto', 'vmap' or "
                             "'sequential'")
    pset, channels, theta0, free = _prepare(model, parameters, channels, starts, free)
    if starts is not None and theta0.ndim != 2:
        raise ParameterError(f"fit_many: starts must have shape (b, {len(pset)}), got "
                             f"{theta0.shape}")
    if free is not None and free.ndim > 2:
        raise ParameterError(f"fit_many: free must have shape ({len(pset)},) or (b, "
                             f"{len(pset)}), got {free.shape}")
    return _fit_many_jit(floats_as_arrays(model), pset, channels, settings, theta0, diagnostics,
                         starts is not None, batched_channels, strategy, free)


def best_fit(results: FitResult) -> FitResult:
    """The converged fit of lowest cost from a batch (multi-start)."""
    cost = np.where(np.asarray(results.converged), np.asarray(results.cost), np.inf)
    if not np.any(np.isfinite(cost)):
        cost = np.asarray(results.cost)
    return results[int(np.nanargmin(cost))]


def replace_channel_data(channels, observed):
    """Channels with new ``observed`` arrays (same order), e.g. for differentiating
    estimates with respect to the data."""
    return tuple(eqx.tree_at(lambda ch: ch.observed, c, jnp.asarray(o, float))
                 for c, o in zip(channels, observed))
