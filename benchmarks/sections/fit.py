"""Section ``fit``: leakage multi-start fit, ``fit_many`` (its default strategy, and vmapped) against a Python loop of ``fit``.

The Chapter 4 symmetric leakage model (K, x_0, k) on synthetic blocked-port
curves (4 supply pressures × 101 inputs, 0.5 % noise), 256 starts log-uniform
within a factor 10 of the truth on each parameter, Levenberg–Marquardt,
rtol 1e-10 / atol 1e-12. The loop runs the same starts through the jitted
single ``fit`` (compiled once: the starts are arrays), on a subset when asked.
"""

import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from hydrajax.workflows.fitting import FitSettings, best_fit, fit, fit_many
from hydrajax.workflows.fitting.solve import default_strategy
from hydrajax.workflows.fitting import leakage as lk

from suite import section

#: starts, and starts timed in the single-fit loop (full run / smoke)
N_STARTS, N_LOOP = 256, 64
N_STARTS_SMOKE, N_LOOP_SMOKE = 8, 4


@section("fit")
def run(ctx, out):
    n, n_loop = (N_STARTS_SMOKE, N_LOOP_SMOKE) if ctx.smoke else (N_STARTS, N_LOOP)
    truth = np.array(lk.THESIS_PARAMETERS)
    x = jnp.linspace(-2e-3, 2e-3, 101)
    pressures = np.array([70.0, 105.0, 137.9, 207.0]) * 1e5
    data = lk.synthetic_blocked_port_data(lk.symmetric_model(lk.THESIS_PARAMETERS), x, pressures,
                                          0.005, jax.random.key(0))
    channels = lk.blocked_port_channels(data)
    model, params = lk.symmetric_model(lk.THESIS_PARAMETERS), lk.symmetric_parameters()
    settings = FitSettings(rtol=1e-10, atol=1e-12, max_steps=300)
    rng = np.random.default_rng(0)
    starts = truth * 10.0 ** rng.uniform(-1, 1, (n, 3))

    t0 = time.perf_counter()
    jax.block_until_ready(fit_many(model, params, channels, settings, starts=starts))
    first_many = time.perf_counter() - t0
    t0 = time.perf_counter()
    many = jax.block_until_ready(fit_many(model, params, channels, settings, starts=starts))
    many_s = time.perf_counter() - t0

    jax.block_until_ready(fit_many(model, params, channels, settings, starts=starts,
                                   strategy="vmap"))
    t0 = time.perf_counter()
    vmapped = jax.block_until_ready(fit_many(model, params, channels, settings, starts=starts,
                                             strategy="vmap"))
    vmap_s = time.perf_counter() - t0

    t0 = time.perf_counter()
    jax.block_until_ready(fit(model, params, channels, settings, initial=starts[0]))
    first_single = time.perf_counter() - t0
    t0 = time.perf_counter()
    singles = [jax.block_until_ready(fit(model, params, channels, settings, initial=s))
               for s in starts[:n_loop]]
    loop_s = time.perf_counter() - t0

    both = np.asarray(many.converged)[:n_loop] & np.array([bool(r.converged) for r in singles])
    est_many = np.asarray(many.estimates)[:n_loop][both]
    est_loop = np.array([np.asarray(r.estimates) for r in singles])[both]
    best = best_fit(many)
    conv = np.asarray(many.converged)
    res = {"starts": n, "loop_starts": n_loop, "fit_many_s": many_s,
           "fit_many_strategy": default_strategy(),
           "fit_many_vmap_s": vmap_s, "per_fit_vmap_ms": vmap_s / n * 1e3,
           # over the starts both strategies converged from (the others stopped at max_steps)
           "estimates_max_rel_dev_vmap_vs_default": float(np.max(np.abs(
               (np.asarray(vmapped.estimates) / np.asarray(many.estimates) - 1)[
                   np.asarray(vmapped.converged) & np.asarray(many.converged)]))),
           "fit_many_first_call_s": first_many, "fit_single_first_call_s": first_single,
           "loop_s": loop_s, "per_fit_many_ms": many_s / n * 1e3,
           "per_fit_loop_ms": loop_s / n_loop * 1e3,
           "speedup_vs_loop": (loop_s / n_loop) / (many_s / n),
           "converged": int(conv.sum()),
           "steps_mean": float(np.asarray(many.num_steps).mean()),
           "steps_max": int(np.asarray(many.num_steps).max()),
           "loop_converged_both": int(both.sum()),
           "estimates_max_rel_dev_many_vs_loop": float(np.max(np.abs(est_many / est_loop - 1)))
           if both.any() else None,
           "best_rel_error_vs_truth": [float(v) for v in np.asarray(best.estimates) / truth - 1],
           "load": os.getloadavg()}
    out["fit"] = res
    out["fit_multistart_speedup_vs_loop"] = res["speedup_vs_loop"]
    print(f"\n== leakage multi-start fit: {n} starts, fit_many {many_s:.2f} s "
          f"({res['per_fit_many_ms']:.2f} ms/fit, first call {first_many:.1f} s), loop of fit on "
          f"{n_loop}: {res['per_fit_loop_ms']:.2f} ms/fit -> {res['speedup_vs_loop']:.1f}x; "
          f"converged {res['converged']}/{n}, steps mean {res['steps_mean']:.1f} max "
          f"{res['steps_max']}, many vs loop (both converged, {res['loop_converged_both']}) "
          f"{res['estimates_max_rel_dev_many_vs_loop']}")
