"""Tracking analysis of closed loops: errors, stability verdicts, β sweeps.

Works on any closed loop built as a ``ValveCylinderSystem`` (or a system that
wraps one) whose controller follows a periodic reference x_d(t) with period T.
Runs use a uniform save grid of ``samples_per_period`` points per period over
``n_periods`` periods (:func:`time_grid`).

Stability verdict. Near the stability boundary the error grows or decays very
slowly, so neither a threshold on the error nor a NaN decides it. For a loop
forced by a T-periodic reference the error is e = e_per + e_free, a T-periodic
forced part plus the free response. The period difference
Δ_k(t) = e(t + kT) − e(t + (k−1)T) removes e_per exactly (for a linear loop,
and to first order otherwise) and leaves the free response, whose envelope
grows like exp(σ t). σ [1/s] is the least-squares slope of log RMS(Δ_k) against
time over the last ``fit_fraction`` of the periods; the loop is *stable* when
σ < 0 and the solve succeeded, *unstable* when σ >= 0 or when the solve stopped
because the motion left the stroke, a pressure left its range or a state
became non-finite (divergence detected by the kernel's events) or when the
spool command reached the valve's stroke ±L during the fitted periods (the free
response grew until the valve saturated: the oscillation is then bounded by
the saturation, not by the loop, and the period difference no longer measures
it), and *undetermined* when the solver itself gave up. Periods whose RMS(Δ_k)
is below the noise floor — the largest of ``noise_floor`` [m],
``relative_noise_floor``·max|e| and ``motion_noise_floor``·max|x_p|: integration
noise — are left out of the fit; if fewer than three remain the free response
has died out: σ = −∞, stable. The relative floors must sit well above the
solver's relative error (defaults 1e-4 and 1e-6 against rtol = 1e-8): a loop
that tracks almost exactly has an error made of integration noise, whose
period differences do not decay.
"""

from __future__ import annotations

import enum

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..kernel.simulate import simulate
from ..kernel.solver import SolverSettings
from ..kernel.status import Status


class Verdict(enum.IntEnum):
    """Stability verdict of one scenario."""

    UNSTABLE = 0
    STABLE = 1
    UNDETERMINED = 2


#: Statuses that mean the motion diverged (the kernel stopped it).
DIVERGED = (Status.OUT_OF_STROKE, Status.PRESSURE_OUT_OF_RANGE, Status.NON_FINITE)


def time_grid(period, n_periods: int, samples_per_period: int):
    """Save times 0, T/N, …, n_periods·T [s] (n_periods·N + 1 points)."""
    if n_periods < 4 or samples_per_period < 8:
        raise ValueError(f"time_grid(n_periods={n_periods}, samples_per_period="
                         f"{samples_per_period}): need n_periods >= 4 and "
                         "samples_per_period >= 8")
    return jnp.linspace(0.0, n_periods * period, n_periods * samples_per_period + 1)


def growth_rate(error, period, samples_per_period: int, fit_fraction=0.5, noise_floor=1e-10):
    """σ [1/s], the growth rate of the free response in ``error`` (see module doc).

    Args:
        error: e on :func:`time_grid` [m], shape (n_periods·N + 1,).
        period: T [s].
        samples_per_period: N (static).
        fit_fraction: share of the last periods used in the fit (0, 1].
        noise_floor: RMS(Δ_k) below which a period is integration noise [m].
    """
    n = samples_per_period
    per = error[1:].reshape(-1, n)  # (n_periods, N)
    n_periods = per.shape[0]
    rms = jnp.sqrt(jnp.mean((per[1:] - per[:-1]) ** 2, axis=1))  # k = 1 … n_periods−1
    k = jnp.arange(1, n_periods)
    start = n_periods - max(3, int(round(fit_fraction * (n_periods - 1))))
    use = (k >= start) & (rms > noise_floor) & jnp.isfinite(rms)
    w = use.astype(float)
    tk = k * period
    logr = jnp.log(jnp.where(use, rms, 1.0))
    count = jnp.sum(w)
    t_mean = jnp.sum(w * tk) / jnp.maximum(count, 1.0)
    l_mean = jnp.sum(w * logr) / jnp.maximum(count, 1.0)
    slope = (jnp.sum(w * (tk - t_mean) * (logr - l_mean))
             / jnp.maximum(jnp.sum(w * (tk - t_mean) ** 2), 1e-300))
    return jnp.where(count >= 3, slope, -jnp.inf)


def verdict(status, sigma, saturated=False):
    """:class:`Verdict` code from the solve status, the growth rate σ and whether
    the spool saturated during the fitted periods."""
    diverged = jnp.asarray(saturated)
    for s in DIVERGED:
        diverged = diverged | (status == s)
    ok = status == Status.SUCCESS
    stable = ok & (sigma < 0) & ~diverged
    unstable = diverged | (ok & ~(sigma < 0))
    return jnp.where(stable, Verdict.STABLE,
                     jnp.where(unstable, Verdict.UNSTABLE, Verdict.UNDETERMINED))


def tracking_metrics(system, reference, period, n_periods: int, samples_per_period: int,
                     settings: SolverSettings, spool_stroke, noise_floor=1e-12,
                     relative_noise_floor=1e-4, motion_noise_floor=1e-6, fit_fraction=0.5,
                     adjoint=None):
    """Simulate one closed loop and summarise its tracking (jit/vmap friendly).

    Returns a dict of scalars: ``max_error`` (max |e| over the run) [m],
    ``ss_error`` (max |e| over the last period) [m], ``growth_rate`` σ [1/s],
    ``verdict`` (:class:`Verdict`), ``status`` (:class:`Status`),
    ``saturation_fraction`` (share of saved samples with |x_v| >= L) [-],
    ``num_steps``; plus ``ts``, ``error`` and ``x_v`` time series.
    Metrics of a run that stopped early are computed over the reached part."""
    ts = time_grid(period, n_periods, samples_per_period)
    res = simulate(system, ts, settings, adjoint=adjoint)
    xd = jax.vmap(reference)(ts)
    e = res.states[:, 0] - xd
    reached = jnp.isfinite(e)
    abs_e = jnp.where(reached, jnp.abs(e), 0.0)
    last = ts >= ts[-1] - period
    x_max = jnp.max(jnp.where(reached, jnp.abs(res.states[:, 0]), 0.0))
    floor = jnp.maximum(jnp.maximum(noise_floor, relative_noise_floor * jnp.max(abs_e)),
                        motion_noise_floor * x_max)
    sigma = growth_rate(e, period, samples_per_period, fit_fraction, floor)
    xv = res.outputs["x_v"]
    at_limit = reached & (jnp.abs(xv) >= spool_stroke)
    sat = jnp.sum(at_limit) / jnp.maximum(jnp.sum(reached), 1)
    n_fit = max(3, int(round(fit_fraction * (n_periods - 1))))
    fitted = ts >= ts[-1] - n_fit * period
    saturated_late = jnp.any(at_limit & fitted)
    return {
        "max_error": jnp.max(abs_e),
        "ss_error": jnp.where(res.status == Status.SUCCESS, jnp.max(jnp.where(last, abs_e, 0.0)),
                              jnp.inf),
        "growth_rate": sigma,
        "verdict": verdict(res.status, sigma, saturated_late),
        "status": res.status,
        "saturation_fraction": sat,
        "num_steps": res.num_steps,
        "ts": ts,
        "error": e,
        "x_v": xv,
    }


def with_bulk_modulus(system, bulk_modulus):
    """``system`` with its plant cylinder's β replaced (works through wrappers
    that hold the plant as ``.plant``)."""
    if hasattr(system, "cylinder"):
        return eqx.tree_at(lambda s: s.cylinder.bulk_modulus, system, bulk_modulus)
    return eqx.tree_at(lambda s: s.plant.cylinder.bulk_modulus, system, bulk_modulus)


def make_runner(system, reference, period, n_periods: int, samples_per_period: int,
                settings: SolverSettings, spool_stroke, **options):
    """A compiled function β [Pa] -> :func:`tracking_metrics` dict (vmappable over β).
    ``options`` go to :func:`tracking_metrics` (noise floors, fit fraction)."""

    @eqx.filter_jit
    def run(beta):
        return tracking_metrics(with_bulk_modulus(system, beta), reference, period, n_periods,
                                samples_per_period, settings, spool_stroke, **options)

    return run


def beta_sweep(run, betas, keep_series: bool = False):
    """``run`` (from :func:`make_runner`) vmapped over an array of β [Pa].

    Returns numpy arrays per metric (time series dropped unless ``keep_series``)."""
    out = eqx.filter_jit(jax.vmap(run))(jnp.asarray(betas, float))
    out = {k: np.asarray(v) for k, v in out.items()
           if keep_series or k not in ("ts", "error", "x_v")}
    out["beta"] = np.asarray(betas, float)
    return out


def bisect_marginal(run, beta_unstable, beta_stable, rtol=1e-3, max_iter=60):
    """β at the stability boundary by bisection (geometric) on the verdict of ``run``.

    Args:
        run: β -> metrics dict (:func:`make_runner`).
        beta_unstable, beta_stable: a bracket [Pa]: unstable at the first, stable
            at the second (checked).
        rtol: stop when the bracket's relative width is below this.
    Returns (β*, bracket (lo, hi), evaluations as a list of (β, verdict, σ))."""
    history = []

    def judge(beta):
        m = run(jnp.asarray(beta, float))
        v, s = int(m["verdict"]), float(m["growth_rate"])
        history.append((float(beta), v, s))
        if v == Verdict.UNDETERMINED:
            raise RuntimeError(f"bisect_marginal: the solve at beta={beta:.6g} Pa failed "
                               f"(status {Status(int(m['status'])).name}); no verdict")
        return v == Verdict.STABLE

    lo, hi = float(beta_unstable), float(beta_stable)
    if judge(lo):
        raise ValueError(f"bisect_marginal(beta_unstable={lo:.6g} Pa): the loop is stable there")
    if not judge(hi):
        raise ValueError(f"bisect_marginal(beta_stable={hi:.6g} Pa): the loop is unstable there")
    for _ in range(max_iter):
        if abs(hi / lo - 1.0) < rtol:
            break
        mid = float(np.sqrt(lo * hi))
        if judge(mid):
            hi = mid
        else:
            lo = mid
    return float(np.sqrt(lo * hi)), (lo, hi), history


def robust_range(ratios, verdicts, max_errors, error_bound):
    """The largest contiguous run of grid points with a stable verdict and
    max error < ``error_bound``, as (lo, hi) of ``ratios``; None if there is none."""
    good = (np.asarray(verdicts) == Verdict.STABLE) & (np.asarray(max_errors) < error_bound)
    best, start = None, None
    for i, g in enumerate(list(good) + [False]):
        if g and start is None:
            start = i
        if not g and start is not None:
            if best is None or i - start > best[1] - best[0]:
                best = (start, i)
            start = None
    if best is None:
        return None
    r = np.asarray(ratios)
    return float(r[best[0]]), float(r[best[1] - 1])


# --- the linearised closed loop under exact cancellation --------------------------

def closed_loop_polynomial(bulk_modulus, mass, damping, stiffness, position_gain,
                           velocity_gain, force_gain):
    """Coefficients (a_3, a_2, a_1, a_0) of the error dynamics' characteristic polynomial.

    With exact cancellation the plant under law (5.11) is εḞ = −K(F − h) (5.12b);
    with y = F − h, m(ë + k_v ė + k_p e) = y (5.14a), and Ḟ − Ḟ_d = m e''' + b ë + k ė
    from (5.12a), this is the linear third-order error equation

        m e''' + (b + cm) ë + (k + c m k_v) ė + c m k_p e = −Ḟ_d,   c = βK,

    whose characteristic polynomial, divided by m, is
    s³ + (b/m + c) s² + (k/m + c k_v) s + c k_p."""
    c = bulk_modulus * force_gain
    return (1.0, damping / mass + c, stiffness / mass + c * velocity_gain, c * position_gain)


def routh_hurwitz_boundary(mass, damping, stiffness, position_gain, velocity_gain,
                           force_gain):
    """(β_low, β*) [Pa]: the loop of :func:`closed_loop_polynomial` is unstable for
    β_low < β < β* and stable outside (all coefficients are positive for β > 0).

    Routh–Hurwitz for s³ + a_2 s² + a_1 s + a_0 requires a_2 a_1 > a_0:
    (b/m + c)(k/m + c k_v) > c k_p, i.e. the quadratic in c = βK

        k_v c² + (b k_v/m + k/m − k_p) c + b k/m² > 0,

    negative between its roots c_1 < c_2 (real when
    (k_p − k/m − b k_v/m)² > 4 k_v b k/m²). Returns (c_1/K, c_2/K); β* = c_2/K is
    the marginal-stability point. Differentiable (``jax.grad``)."""
    m, b, k = mass, damping, stiffness
    qa = velocity_gain
    qb = b * velocity_gain / m + k / m - position_gain
    qc = b * k / m**2
    disc = jnp.sqrt(qb * qb - 4 * qa * qc)
    c1 = (-qb - disc) / (2 * qa)
    c2 = (-qb + disc) / (2 * qa)
    return c1 / force_gain, c2 / force_gain


def error_frequency_response(omega, bulk_modulus, mass, damping, stiffness, position_gain,
                             velocity_gain, force_gain):
    """E(jω)/X_d(jω) of the exactly cancelled loop [-]:
    −jω(m(jω)² + b jω + k) / (m·P(jω)), P of :func:`closed_loop_polynomial`."""
    s = 1j * omega
    a3, a2, a1, a0 = closed_loop_polynomial(bulk_modulus, mass, damping, stiffness,
                                            position_gain, velocity_gain, force_gain)
    return -s * (mass * s * s + damping * s + stiffness) / (mass * (a3 * s**3 + a2 * s**2
                                                                     + a1 * s + a0))
