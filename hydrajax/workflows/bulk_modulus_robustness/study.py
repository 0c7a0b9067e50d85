"""The bulk-modulus robustness study (thesis Section 5.5 and past it): β sweeps of
the closed loops of :mod:`.loop`, their stability verdicts and robust ranges, the
marginal β by bisection, a drifting β, a leaking valve and the feasibility margins.
The metrics and verdicts are those of :mod:`.tracking`; :func:`robustness_summary` is
the one computation of the headline numbers, for the study's own sweeps and for a
``hydrajax run`` dataset (:mod:`.analysis`)."""

from __future__ import annotations

import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from ...components.inputs.cubic_spline import CubicSplineSignal
from ...components.inputs.sine import Sine
from ...components.valves.servo import LeakyServovalve
from ...kernel.simulate import simulate
from ...kernel.status import Status
from ...systems.linear import routh_hurwitz_boundary
from ...systems.varying_bulk_modulus import VaryingBulkModulusSystem
from . import tracking
from .loop import (
    DAMPING,
    FLOW_COEFFICIENT,
    FORCE_GAIN,
    MASS,
    NOMINAL_BULK_MODULUS,
    RETURN_PRESSURE,
    SETTINGS,
    SINE_AMPLITUDE,
    SINE_FREQUENCY,
    SPOOL_STROKE,
    STIFFNESS,
    STROKE,
    SUPPLY_PRESSURE,
    controller_for,
    gains,
    reference,
    singular_perturbation_controller,
    system,
)

#: Save grids of the study, per trajectory: (periods simulated, samples per period,
#: periods in the metric window). The sweep configs use the same grids
#: (``[time]`` periods, points_per_period, metric_periods), so that the two give the
#: same numbers (:mod:`.tracking`, "Metric window").
GRIDS = {"sine": (20, 100, 10), "spline": (6, 200, 3)}
#: Max-error bound of the robust range: 2 % of the sine amplitude [m].
ERROR_BOUND = 0.02 * SINE_AMPLITUDE


@functools.lru_cache(maxsize=None)
def runner(trajectory: str, controller: str = "singular_perturbation", settings=SETTINGS):
    """Compiled β [Pa] -> tracking metrics for one trajectory and controller, over the
    metric window of :data:`GRIDS`. Cached: one function (one compilation) per
    (trajectory, controller, settings) in a process."""
    ref, period = reference(trajectory)
    n_periods, spp, window = GRIDS[trajectory]
    return tracking.make_runner(system(ref, controller=controller_for(controller, ref)), ref,
                                period, n_periods, spp, settings, SPOOL_STROKE,
                                window_periods=window)


def drifting_bulk_modulus(duration, start=NOMINAL_BULK_MODULUS, end=0.2 * NOMINAL_BULK_MODULUS):
    """β(t) [Pa] falling smoothly from ``start`` at t = 0 to ``end`` at ``duration`` [s]:
    the clamped cubic through (0, start), (duration/2, mean), (duration, end) with
    zero end slopes."""
    return CubicSplineSignal.through([0.0, duration / 2, duration],
                                     [start, (start + end) / 2, end], "clamped", (0.0, 0.0))


def drifting_beta_run(trajectory: str = "sine", end_ratio=0.2, settings=SETTINGS):
    """Closed loop (SP controller) while β drifts from β_nom to ``end_ratio``·β_nom over
    the run (:class:`~hydrajax.systems.varying_bulk_modulus.VaryingBulkModulusSystem`).
    Returns the tracking-metrics dict (window: the last half of the run, where β is
    lowest) plus ``period_max_error`` (max |e| per period) [m] and ``beta`` (β at the
    save times) [Pa]. The stability verdict is dropped: the
    period-difference test assumes a time-invariant loop, and here the forced
    error itself changes from period to period as β falls."""
    ref, period = reference(trajectory)
    n_periods, spp, _ = GRIDS[trajectory]
    beta = drifting_bulk_modulus(n_periods * period, NOMINAL_BULK_MODULUS,
                                 end_ratio * NOMINAL_BULK_MODULUS)
    sys = VaryingBulkModulusSystem(system(ref), beta)
    out = tracking.tracking_metrics(sys, ref, period, n_periods, spp, settings, SPOOL_STROKE)
    e = np.asarray(out["error"])
    out = {k: np.asarray(v) for k, v in out.items() if k not in ("verdict", "growth_rate")}
    out["period_max_error"] = np.abs(e[1:]).reshape(n_periods, spp).max(axis=1)
    out["beta"] = np.asarray(jax.vmap(beta)(out["ts"]))
    return out


def saturation_report(ratios, saturation_fraction, status):
    """Where the spool command reached ±L: None if nowhere on the grid, else
    {"ratio_min", "ratio_max" (β/β_nom of the grid points with saturation),
    "points", "max_fraction", "mean_fraction" (share of the metric window at ±L, over
    those points) [-], "unmeasured" (grid points whose run stopped early: no window,
    saturation not measured)}."""
    frac = np.asarray(saturation_fraction, float)
    ratios = np.asarray(ratios, float)
    unmeasured = int(np.sum(np.asarray(status) != Status.SUCCESS))
    hit = np.isfinite(frac) & (frac > 0)
    if not hit.any():
        return None if unmeasured == 0 else {"points": 0, "unmeasured": unmeasured}
    return {"ratio_min": float(ratios[hit].min()), "ratio_max": float(ratios[hit].max()),
            "points": int(hit.sum()), "max_fraction": float(frac[hit].max()),
            "mean_fraction": float(frac[hit].mean()), "unmeasured": unmeasured}


def sweep_summary(ratios, results):
    """Verdicts, robust ranges and saturation of one trajectory's β sweep (the part of
    :func:`robustness_summary` that needs no solve).

    Args:
        ratios: β/β_nom of the grid, increasing, shape (n,).
        results: {controller: {"status", "growth_rate", "max_error",
            "saturation_fraction"}}, arrays of shape (n,) over the metric window.
    Returns {"verdicts": {controller: Verdict codes}, "robust_range_by_controller":
    {controller: [lo, hi] or None}, "saturation": {controller: saturation_report}}.
    Robust: :func:`~hydrajax.workflows.bulk_modulus_robustness.tracking.robust_mask` with max error <=
    :data:`ERROR_BOUND` (stable — no divergence, σ < 0, spool inside ±L over the
    window — and max |e| over the window <= 1 mm)."""
    out = {"verdicts": {}, "robust_range_by_controller": {}, "saturation": {}}
    for ctrl, r in results.items():
        v = np.asarray(tracking.verdict(jnp.asarray(r["status"]), jnp.asarray(r["growth_rate"]),
                                        jnp.nan_to_num(jnp.asarray(r["saturation_fraction"]))))
        out["verdicts"][ctrl] = v
        rr = tracking.robust_range(ratios, v, r["max_error"], ERROR_BOUND)
        out["robust_range_by_controller"][ctrl] = None if rr is None else list(rr)
        out["saturation"][ctrl] = saturation_report(ratios, r["saturation_fraction"],
                                                    r["status"])
    return out


def marginal_bracket(ratios, verdicts):
    """(lo, hi) β/β_nom of the grid points around the stability boundary: the last
    non-stable point below the run of stable points that reaches the top of the
    grid, and the first point of that run; None if there is no such crossing."""
    stable = np.asarray(verdicts) == tracking.Verdict.STABLE
    below = np.where(~stable)[0]
    if below.size == 0 or below[-1] + 1 >= stable.size:
        return None
    return float(ratios[below[-1]]), float(ratios[below[-1] + 1])


def marginal_ratio(run, bracket, rtol=1e-3):
    """β*/β_nom by bisection on the verdict of ``run`` inside ``bracket`` (β/β_nom).
    Returns {"beta_marginal_ratio", "beta_marginal_bracket_ratio"}."""
    b, (lo, hi), _ = tracking.bisect_marginal(run, bracket[0] * NOMINAL_BULK_MODULUS,
                                              bracket[1] * NOMINAL_BULK_MODULUS, rtol)
    return {"beta_marginal_ratio": b / NOMINAL_BULK_MODULUS,
            "beta_marginal_bracket_ratio": [lo / NOMINAL_BULK_MODULUS,
                                            hi / NOMINAL_BULK_MODULUS]}


#: What "robust" means in a summary (:func:`sweep_summary`).
ROBUST_DEFINITION = (f"stable (no divergence, growth < 0, spool inside ±L over the window) "
                     f"and max error over the window <= {ERROR_BOUND:g} m")
_SP = "singular_perturbation"


def robustness_summary(ratios, results, trajectory: str, controller_gains=None,
                       settings=SETTINGS, bisection_rtol=1e-3) -> dict:
    """The Section 5.5 headline numbers of one trajectory's β sweep — the one computation
    behind :func:`robustness_study` and the ``ch5_robustness`` analysis of ``hydrajax run``.

    From the arrays (no solve): each controller's verdicts, robust range and spool
    saturation (:func:`sweep_summary`), the errors at the grid point nearest β_nom, and
    the grid points bracketing the SP loop's stability boundary
    (:func:`marginal_bracket`); the Routh–Hurwitz boundary of the cancelled loop in
    closed form. On the sine, with the Section 5.5 gains, by extra solves of the SP loop
    (:func:`runner`): the errors exactly at β_nom and the marginal β by bisection inside
    the grid bracket (:func:`marginal_ratio`).

    Args:
        ratios: β/β_nom of the grid, increasing, shape (n,).
        results: {controller: {"status", "growth_rate" (σ per any time unit: only its
            sign is read), "max_error" [m], "ss_error" [m], "saturation_fraction" [-]}},
            arrays of shape (n,) over the metric window; ``saturation_fraction`` None
            where it was not measured (the verdicts then ignore saturation; a note says so).
        trajectory: ``"sine"`` or ``"spline"``, the reference of the runs.
        controller_gains: (k_p [1/s²], k_v [1/s], K [m²/(N·s)]) of the SP loop of the runs
            (default: Section 5.5's, :func:`~.loop.gains` and :data:`~.loop.FORCE_GAIN`);
            other gains get the closed-form boundary and no extra solves.
        settings, bisection_rtol: solver settings and relative bracket width of the
            extra solves.
    Returns a dict of plain numbers (JSON-ready): ``trajectory``, ``robust_definition``,
    ``robust_range_by_controller``, ``saturation``, [``note_saturation``],
    ``errors_near_nominal``, ``beta_marginal_ratio_analytic``; with the SP loop also
    ``robust_range``, ``beta_marginal_grid_bracket_ratio`` and either ``note`` (other
    gains, or the spline) or ``max_error_nominal``, ``ss_error_nominal`` [m],
    ``beta_marginal_ratio`` (None without a bracket), ``beta_marginal_bracket_ratio``."""
    ratios = np.asarray(ratios, float)
    unmeasured = [c for c, r in results.items() if r.get("saturation_fraction") is None]
    measured = {c: r if c not in unmeasured else
                {**r, "saturation_fraction": np.zeros(np.shape(r["max_error"]))}
                for c, r in results.items()}
    s = sweep_summary(ratios, measured)
    out = {"trajectory": trajectory,
           "robust_definition": ROBUST_DEFINITION,
           "robust_range_by_controller": s["robust_range_by_controller"],
           "saturation": s["saturation"]}
    if unmeasured:
        out["note_saturation"] = ("no saturation measured for " + ", ".join(unmeasured)
                                  + ": their verdicts ignore spool saturation")
    i_nom = int(np.argmin(np.abs(np.log(ratios))))
    out["errors_near_nominal"] = {
        "beta_ratio": float(ratios[i_nom]),
        **{c: {"max_error": float(r["max_error"][i_nom]), "ss_error": float(r["ss_error"][i_nom])}
           for c, r in results.items()}}
    section_5_5 = (*gains(), FORCE_GAIN)
    kp, kv, force_gain = section_5_5 if controller_gains is None else controller_gains
    _, beta_star = routh_hurwitz_boundary(MASS, DAMPING, STIFFNESS, kp, kv, force_gain)
    out["beta_marginal_ratio_analytic"] = float(beta_star) / NOMINAL_BULK_MODULUS
    if _SP not in results:
        return out
    out["robust_range"] = s["robust_range_by_controller"][_SP]
    bracket = marginal_bracket(ratios, s["verdicts"][_SP])
    out["beta_marginal_grid_bracket_ratio"] = None if bracket is None else list(bracket)
    if not np.allclose([kp, kv, force_gain], section_5_5, rtol=1e-12):
        out["note"] = ("controller gains differ from the Section 5.5 set: the bisection and "
                       "the β_nom errors (extra solves at that set) are not computed")
        return out
    if trajectory != "sine":
        out["note"] = ("the bisection and the exact β_nom errors are computed on the sine "
                       "(sweeps/ch5_bulk_modulus.toml); here: the grid bracket and the "
                       "nearest grid point")
        return out
    run = runner(trajectory, _SP, settings)
    nominal = run(NOMINAL_BULK_MODULUS)
    out["max_error_nominal"] = float(nominal["max_error"])
    out["ss_error_nominal"] = float(nominal["ss_error"])
    if bracket is None:
        out["beta_marginal_ratio"] = None  # no unstable-to-stable crossing on the grid
    else:
        out.update(marginal_ratio(run, bracket, bisection_rtol))
    return out


def robustness_study(n_points: int = 200, ratio_range=(0.05, 10.0),
                     controllers=("singular_perturbation", "feedback_linearising", "pid"),
                     trajectories=("sine", "spline"), bisection_rtol=1e-3, settings=SETTINGS):
    """β sweeps, marginal stability and robust ranges of Section 5.5 (and past it).

    Runs every controller over ``n_points`` log-spaced β/β_nom in ``ratio_range`` on
    each trajectory (metrics over the metric window of :data:`GRIDS`, as in
    ``hydrajax run sweeps/ch5_*.toml``), then :func:`robustness_summary` per trajectory.
    Returns (summaries {trajectory: :func:`robustness_summary` dict — the entries the
    ``ch5_robustness`` analysis adds to ``summary.json``}, sweeps
    {(controller, trajectory): arrays of :func:`~.tracking.tracking_metrics` over β,
    with ``beta`` [Pa] and ``ratio``})."""
    ratios = np.geomspace(ratio_range[0], ratio_range[1], n_points)
    sweeps, summaries = {}, {}
    for traj in trajectories:
        results = {}
        for ctrl in controllers:
            out = tracking.beta_sweep(runner(traj, ctrl, settings), ratios * NOMINAL_BULK_MODULUS)
            out["ratio"] = ratios
            sweeps[(ctrl, traj)] = results[ctrl] = out
        summaries[traj] = robustness_summary(ratios, results, traj, settings=settings,
                                             bisection_rtol=bisection_rtol)
    return summaries, sweeps


def max_error_of_gains(gain_vector, trajectory: str = "sine", bulk_modulus=NOMINAL_BULK_MODULUS,
                       n_periods: int = 4, samples_per_period: int = 50, settings=SETTINGS):
    """Max tracking error [m] of the SP loop as a function of (k_p [1/s²], k_v [1/s],
    K [m²/(N·s)]), differentiable in forward mode (``jax.jacfwd``): the solve uses
    ``diffrax.ForwardMode``. The max is over the saved samples of the metric window
    (the last ``n_periods // 2`` periods), so its derivative is that of the sample
    where |e| peaks."""
    ref, period = reference(trajectory)
    kp, kv, kk = gain_vector[0], gain_vector[1], gain_vector[2]
    ctrl = singular_perturbation_controller(ref, kp, kv, kk)
    sys = system(ref, bulk_modulus, ctrl)
    out = tracking.tracking_metrics(sys, ref, period, n_periods, samples_per_period, settings,
                                    SPOOL_STROKE, adjoint=diffrax.ForwardMode())
    return jnp.asarray(out["max_error"])


def leakage_study(amplitude=1e-3, null_opening=5e-6, leakage_gain=2.0, n_periods: int = 20,
                  samples_per_period: int = 100, settings=SETTINGS):
    """Tracking near null with a leaking servovalve in the plant (thesis Ch. 4 model,
    :class:`~hydrajax.components.valves.servo.LeakyServovalve`, K = α, x_0, k) while
    the controller assumes the leak-free critically centred valve. Sine of
    ``amplitude`` [m] at 10 Hz; returns {"leak_free": metrics, "leaking": metrics}
    (max/steady errors [m], verdicts) at β_nom. Defaults: x_0 = 5 µm (null
    leakage Q_S(0) = √2 α x_0 (P_S − P_R)^½ ≈ 3.2e-5 m³/s ≈ 1.9 L/min), k = 2."""
    ref = Sine(amplitude, SINE_FREQUENCY)
    period = 1.0 / SINE_FREQUENCY
    leaky = LeakyServovalve.symmetric(FLOW_COEFFICIENT, null_opening, leakage_gain)
    out = {}
    for name, valve in (("leak_free", None), ("leaking", leaky)):
        sys = system(ref, valve=valve)
        m = tracking.tracking_metrics(sys, ref, period, n_periods, samples_per_period, settings,
                                      SPOOL_STROKE)
        out[name] = {k: np.asarray(v) for k, v in m.items()}
    return out


def feasibility_margins(trajectory: str, controller: str = "singular_perturbation",
                        bulk_modulus=NOMINAL_BULK_MODULUS, settings=SETTINGS):
    """How far a run stays from the plant's limits (one simulation).

    Returns {"status", "spool_use" (max |x_v|/L), "pressure_min", "pressure_max" [Pa],
    "pressure_margin" (min distance of P_1, P_2 to P_R or P_S) [Pa],
    "stroke_use" (max |x_p|/(S/2)), "max_error" [m]}."""
    ref, period = reference(trajectory)
    n_periods, spp, _ = GRIDS[trajectory]
    ts = tracking.time_grid(period, n_periods, spp)
    sys = system(ref, bulk_modulus, controller_for(controller, ref))
    res = simulate(sys, ts, settings)
    p = np.asarray(res.states[:, 2:4])
    x = np.asarray(res.states[:, 0])
    e = x - np.asarray(jax.vmap(ref)(ts))
    return {
        "status": int(res.status),
        "spool_use": float(np.max(np.abs(np.asarray(res.outputs["x_v"]))) / SPOOL_STROKE),
        "pressure_min": float(p.min()),
        "pressure_max": float(p.max()),
        "pressure_margin": float(min(p.min() - RETURN_PRESSURE, SUPPLY_PRESSURE - p.max())),
        "stroke_use": float(np.max(np.abs(x)) / (STROKE / 2)),
        "max_error": float(np.max(np.abs(e))),
    }
