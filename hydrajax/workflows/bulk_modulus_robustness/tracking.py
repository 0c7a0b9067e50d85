"""Tracking analysis of closed loops: errors, stability verdicts, β sweeps (Chapter 5).

Works on any closed loop built as a ``ValveCylinderSystem`` (or a system that
wraps one) whose controller follows a periodic reference x_d(t) with period T.
Runs use a uniform save grid of ``samples_per_period`` points per period over
``n_periods`` periods (:func:`time_grid`).

Metric window. Every per-run number is taken over the *metric window*, the
last ``window_periods`` whole periods of the run (samples
[(n_periods − window_periods)·N, n_periods·N), the final sample excluded) —
the same window, sample for sample, as the sweep engine's ``time.metric_periods``,
so that a β sweep run here and the same sweep run by ``hydrajax run`` give the
same numbers. The first periods, where the start-up transient lives, are left
out; a slowly decaying free response near the stability boundary is not.
:func:`window_metrics` is the one definition; the engine's metric kinds
(``max_abs``, ``last_period_max_abs``, ``growth_per_period``,
``fraction_at_limit``) compute the same quantities from the same samples.

Stability verdict. Near the stability boundary the error grows or decays very
slowly, so neither a threshold on the error nor a NaN decides it. For a loop
forced by a T-periodic reference the error is e = e_per + e_free, a T-periodic
forced part plus the free response. The period difference
Δ_k(t) = e(t + kT) − e(t + (k−1)T) removes e_per exactly (for a linear loop,
and to first order otherwise) and leaves the free response, whose envelope
grows like exp(σ t). σ [1/s] is the least-squares slope of log RMS(Δ_k) against
time over the period differences inside the metric window (:func:`window_growth`).
The loop is *stable* when σ < 0, the solve succeeded and the spool command
stayed inside ±L over the window; *unstable* when σ >= 0, when the solve
stopped because the motion left the stroke, a pressure left its range or a
state became non-finite (divergence detected by the kernel's events), or when
the spool command reached the valve's stroke ±L in the window (a free response
that grew until the valve saturated is then bounded by the valve, not by the
loop: the period differences stop growing and σ scatters about 0 with either
sign, so decay cannot be certified); *undetermined* when the solver itself gave
up. Periods whose RMS(Δ_k) is below the noise floor — the largest of
1e-12 m, 1e-4·max|e| and 1e-6·max|x_d| over the window (:data:`NOISE_FLOORS`):
integration noise — are left
out of the fit; if fewer than two remain the free response has died out:
σ = −∞, stable. The relative floors must sit well above the solver's relative
error (defaults 1e-4 and 1e-6 against rtol = 1e-8): a loop that tracks almost
exactly has an error made of integration noise, whose period differences do
not decay.
"""

from __future__ import annotations

import enum

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..._checks import ParameterError
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ...kernel.status import Status
from ...systems.circuit import Circuit
from ..sweep.metrics.saturation import fraction_at_limit


class Verdict(enum.IntEnum):
    """Stability verdict of one scenario."""

    UNSTABLE = 0
    STABLE = 1
    UNDETERMINED = 2


#: Statuses that mean the motion diverged (the kernel stopped it).
DIVERGED = (Status.OUT_OF_STROKE, Status.PRESSURE_OUT_OF_RANGE, Status.NON_FINITE)

#: Default noise floors of :func:`window_growth`: absolute [m], relative to
#: max|e| [-], relative to max|x_d| [-].
NOISE_FLOORS = (1e-12, 1e-4, 1e-6)


def time_grid(period, n_periods: int, samples_per_period: int):
    """Save times 0, T/N, …, n_periods·T [s] (n_periods·N + 1 points)."""
    if n_periods < 4 or samples_per_period < 8:
        raise ValueError(f"time_grid(n_periods={n_periods}, samples_per_period="
                         f"{samples_per_period}): need n_periods >= 4 and "
                         "samples_per_period >= 8")
    n = n_periods * samples_per_period + 1
    # the same arithmetic as the sweep engine's grid: t_i = i / (N f), f = 1/T
    return jnp.arange(n, dtype=float) / (samples_per_period * (1.0 / period))


def window_slice(n_periods: int, samples_per_period: int, window_periods: int) -> slice:
    """Indices of the metric window on :func:`time_grid` (see module doc)."""
    if not 2 <= window_periods <= n_periods:
        raise ValueError(f"window_slice(window_periods={window_periods}): need "
                         f"2 <= window_periods <= n_periods = {n_periods}")
    end = n_periods * samples_per_period
    return slice(end - window_periods * samples_per_period, end)


def window_growth(error, reference, window_periods: int, period=1.0,
                  noise_floors=NOISE_FLOORS):
    """σ, the growth rate of the free response in ``error`` [1/(unit of period)].

    Args:
        error: e over the metric window [m], shape (window_periods·N,), whole periods.
        reference: x_d over the same samples [m] (sets the motion noise floor).
        window_periods: whole periods in the window (static).
        period: T, in the unit σ is wanted per (1.0: σT per period).
        noise_floors: (absolute [m], relative to max|e|, relative to max|x_d|).
    """
    per = error.reshape(window_periods, -1)
    rms = jnp.sqrt(jnp.mean((per[1:] - per[:-1]) ** 2, axis=1))  # k = 1 … M − 1
    absolute, relative, motion = noise_floors
    floor = jnp.maximum(jnp.maximum(absolute, relative * jnp.max(jnp.abs(error))),
                        motion * jnp.max(jnp.abs(reference)))
    use = (rms > floor) & jnp.isfinite(rms)
    w = use.astype(float)
    tk = jnp.arange(1, window_periods) * period
    logr = jnp.log(jnp.where(use, rms, 1.0))
    count = jnp.sum(w)
    t_mean = jnp.sum(w * tk) / jnp.maximum(count, 1.0)
    l_mean = jnp.sum(w * logr) / jnp.maximum(count, 1.0)
    slope = (jnp.sum(w * (tk - t_mean) * (logr - l_mean))
             / jnp.maximum(jnp.sum(w * (tk - t_mean) ** 2), 1e-300))
    return jnp.where(count >= 2, slope, -jnp.inf)


def window_metrics(error, reference, spool, window_periods: int, period, spool_stroke,
                   noise_floors=NOISE_FLOORS):
    """The per-run numbers over the metric window (one definition, see module doc).

    Args:
        error, reference, spool: e [m], x_d [m] and the commanded spool x_v [m]
            over the window, shape (window_periods·N,).
        window_periods: whole periods in the window; period: T [s].
        spool_stroke: L [m]; the valve saturates where |x_v| >= L.
    Returns {"max_error" [m], "ss_error" (max |e| over the last period) [m],
    "growth_rate" σ [1/s], "saturation_fraction" (share of the window with the
    commanded spool at or beyond ±L) [-]}."""
    per = error.reshape(window_periods, -1)
    return {
        "max_error": jnp.max(jnp.abs(error)),
        "ss_error": jnp.max(jnp.abs(per[-1])),
        "growth_rate": window_growth(error, reference, window_periods, period, noise_floors),
        "saturation_fraction": fraction_at_limit(spool, spool_stroke),
    }


def verdict(status, sigma, saturation_fraction=0.0):
    """:class:`Verdict` code from the solve status, the growth rate σ and the share of
    the metric window with the spool command at ±L (any saturation: unstable)."""
    saturated = jnp.asarray(saturation_fraction) > 0
    diverged = jnp.zeros(jnp.shape(status), bool)
    for s in DIVERGED:
        diverged = diverged | (status == s)
    ok = status == Status.SUCCESS
    stable = ok & (sigma < 0) & ~saturated
    unstable = diverged | (ok & (~(sigma < 0) | saturated))
    return jnp.where(stable, Verdict.STABLE,
                     jnp.where(unstable, Verdict.UNSTABLE, Verdict.UNDETERMINED))


def tracking_metrics(system, reference, period, n_periods: int, samples_per_period: int,
                     settings: SolverSettings, spool_stroke, window_periods: int | None = None,
                     noise_floors=NOISE_FLOORS, adjoint=None):
    """Simulate one closed loop and summarise its tracking (jit/vmap friendly).

    Returns a dict of scalars over the metric window of the last ``window_periods``
    periods (default n_periods // 2; :func:`window_metrics`): ``max_error`` [m],
    ``ss_error`` [m], ``growth_rate`` σ [1/s], ``saturation_fraction`` [-] — NaN
    when the solve did not succeed, as in the sweep engine — plus ``verdict``
    (:class:`Verdict`), ``status`` (:class:`Status`), ``max_error_run`` (max |e|
    over the whole reached run, start-up included) [m], ``num_steps``; and the
    ``ts``, ``error`` and ``x_v`` time series."""
    if window_periods is None:
        window_periods = n_periods // 2
    ts = time_grid(period, n_periods, samples_per_period)
    res = simulate(system, ts, settings, adjoint=adjoint)
    xd = jax.vmap(reference)(ts)
    xp, xv = position_and_spool(system, res)
    e = xp - xd
    win = window_slice(n_periods, samples_per_period, window_periods)
    ok = res.status == Status.SUCCESS
    m = window_metrics(e[win], xd[win], xv[win], window_periods, period, spool_stroke,
                       noise_floors)
    m = {k: jnp.where(ok, v, jnp.nan) for k, v in m.items()}
    reached = jnp.isfinite(e)
    return {
        **m,
        "verdict": verdict(res.status, m["growth_rate"], m["saturation_fraction"]),
        "status": res.status,
        "max_error_run": jnp.max(jnp.where(reached, jnp.abs(e), 0.0)),
        "num_steps": res.num_steps,
        "ts": ts,
        "error": e,
        "x_v": xv,
    }


def position_and_spool(system, res):
    """(x_p, x_v) at the save times of a closed loop's solve ``res`` [m]: the plant's
    first state and its ``x_v`` output, or, for a :class:`~hydrajax.systems.circuit.Circuit`
    with one controller, the state its controller senses first (the position) and
    its valve's ``x_v``."""
    if isinstance(system, Circuit):
        if len(system.controllers) != 1:
            raise ParameterError(f"position_and_spool: a tracking loop has one controller; "
                                 f"this circuit has {sorted(system.controllers)}")
        ((valve, ctrl),) = system.controllers.items()
        return res.states[:, system.state_index(ctrl.sensors[0])], res.outputs[f"{valve}.x_v"]
    return res.states[:, 0], res.outputs["x_v"]


def with_bulk_modulus(system, bulk_modulus):
    """``system`` with its plant cylinder's β replaced (works through wrappers
    that hold the plant as ``.plant``); for a circuit, every node's β."""
    if isinstance(system, Circuit):
        return eqx.tree_at(lambda c: [n.fluid.bulk_modulus for n in c.nodes.values()], system,
                           [bulk_modulus] * len(system.nodes))
    if hasattr(system, "cylinder"):
        return eqx.tree_at(lambda s: s.cylinder.bulk_modulus, system, bulk_modulus)
    return eqx.tree_at(lambda s: s.plant.cylinder.bulk_modulus, system, bulk_modulus)


def make_runner(system, reference, period, n_periods: int, samples_per_period: int,
                settings: SolverSettings, spool_stroke, **options):
    """A compiled function β [Pa] -> :func:`tracking_metrics` dict (vmappable over β).
    ``options`` go to :func:`tracking_metrics` (window periods, noise floors)."""

    @eqx.filter_jit
    def compiled(beta):
        return tracking_metrics(with_bulk_modulus(system, beta), reference, period, n_periods,
                                samples_per_period, settings, spool_stroke, **options)

    def run(beta):
        # one dtype for every caller (a Python float is weakly typed, a NumPy float is
        # not; either would otherwise compile its own copy)
        return compiled(jnp.asarray(beta, float))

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


def robust_mask(verdicts, max_errors, error_bound):
    """The one definition of a *robust* scenario: verdict STABLE (which excludes
    divergence and spool saturation in the metric window) and max error over the
    window <= ``error_bound`` [m]."""
    return (np.asarray(verdicts) == Verdict.STABLE) & (np.asarray(max_errors) <= error_bound)


def robust_range(ratios, verdicts, max_errors, error_bound):
    """The largest contiguous run of grid points that are robust (:func:`robust_mask`),
    as (lo, hi) of ``ratios``; None if there is none."""
    good = robust_mask(verdicts, max_errors, error_bound)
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
