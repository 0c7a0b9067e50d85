"""Section ``ch5``: the Chapter 5 β sweep (singular-perturbation controller, sine and spline
references; ``hydrajax.workflows.bulk_modulus_robustness``) against scipy ``solve_ivp`` in a loop.

The scipy baseline integrates the same closed-loop right-hand side (the
system's ``vector_field``, jitted once and called with numpy arrays, in the
kernel's scaled states) at the same rtol/atol, on a subset of the stable β
values; the tracking metric max |x_p − x_d| over the same save times must agree
to 1 % relative. Not in ``--smoke``.
"""

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import hydrajax.workflows.bulk_modulus_robustness as robustness
from hydrajax.workflows.bulk_modulus_robustness import tracking

from suite import section

#: β values of the sweep, and those also integrated by scipy (stable ones, spread out)
N_BETA, N_SCIPY = 200, 3


@section("ch5")
def run(ctx, out):
    if ctx.smoke:
        out["ch5"] = {"skipped": "not in --smoke"}
        out["ch5_speedup_vs_scipy"] = None
        return
    from scipy.integrate import solve_ivp  # scipy: optional (the bench extra)

    ratios = np.geomspace(0.05, 10.0, N_BETA)
    st = robustness.SETTINGS
    rows = {}
    total_batch = 0.0
    total_scipy_per = []
    for traj in ("sine", "spline"):
        ref, period = robustness.reference(traj)
        n_periods, spp, _ = robustness.GRIDS[traj]
        system = robustness.system(ref, controller=robustness.controller_for("singular_perturbation", ref))
        run_one = tracking.make_runner(system, ref, period, n_periods, spp, st, robustness.SPOOL_STROKE)
        betas = jnp.asarray(ratios * robustness.NOMINAL_BULK_MODULUS)
        vm = eqx.filter_jit(jax.vmap(run_one))
        t0 = time.perf_counter()
        compiled = vm.lower(betas).compile()
        compile_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = jax.block_until_ready(compiled(betas))
        run_s = time.perf_counter() - t0
        total_batch += run_s
        # the scipy check below takes max |e| over the whole run: compare it with
        # the batch's whole-run figure (``max_error`` is over the metric window)
        max_err = np.asarray(res["max_error_run"])
        status = np.asarray(res["status"])
        steps = np.asarray(res["num_steps"])
        verdict = np.asarray(res["verdict"])
        ok = np.where((status == 0) & (verdict == int(tracking.Verdict.STABLE)))[0]
        pick = ok[np.linspace(0, len(ok) - 1, N_SCIPY).round().astype(int)] if len(ok) else []
        ts = np.asarray(tracking.time_grid(period, n_periods, spp))
        sc_rows = []
        for i in pick:
            s = tracking.with_bulk_modulus(system, jnp.asarray(float(betas[i])))
            scale = np.asarray(s.state_scale())
            f = eqx.filter_jit(lambda t, y, s=s: s.vector_field(t, y))
            f(0.0, jnp.asarray(s.initial_state()))  # compile outside the timing

            def rhs(t, z, f=f, scale=scale):
                return np.asarray(f(t, z * scale)) / scale

            z0 = np.asarray(s.initial_state()) / scale
            t0 = time.perf_counter()
            sol = solve_ivp(rhs, (ts[0], ts[-1]), z0, method="RK45", t_eval=ts,
                            rtol=float(st.rtol), atol=float(st.atol))
            dt = time.perf_counter() - t0
            xd = np.asarray(jax.vmap(ref)(jnp.asarray(ts)))
            err = float(np.max(np.abs(sol.y[0] * scale[0] - xd))) if sol.status == 0 else np.nan
            sc_rows.append({"beta_ratio": float(ratios[i]), "run_s": dt, "nfev": int(sol.nfev),
                            "status": int(sol.status), "max_error": err,
                            "max_error_batch": float(max_err[i]),
                            "rel_dev": abs(err / float(max_err[i]) - 1)})
            total_scipy_per.append(dt)
        rows[traj] = {"n_beta": N_BETA, "compile_s": compile_s, "run_s": run_s,
                      "per_scenario_s": run_s / N_BETA, "steps_mean": float(steps.mean()),
                      "steps_max": int(steps.max()), "n_success": int((status == 0).sum()),
                      "n_stable": int(len(ok)), "scipy": sc_rows,
                      "periods": n_periods, "samples_per_period": spp}
    per_batch = total_batch / (2 * N_BETA)
    per_scipy = float(np.mean(total_scipy_per)) if total_scipy_per else float("nan")
    print("\n== Chapter 5 β sweep (SP controller), batch vs scipy RK45 on the jitted RHS")
    for traj, r in rows.items():
        devs = [x["rel_dev"] for x in r["scipy"]]
        print(f"  {traj}: {r['n_beta']} β, compile {r['compile_s']:.1f} s, run {r['run_s']:.1f} s, "
              f"steps mean {r['steps_mean']:.0f} max {r['steps_max']}, scipy "
              f"{np.mean([x['run_s'] for x in r['scipy']]) if r['scipy'] else float('nan'):.2f} s/scn, "
              f"max rel dev {max(devs) if devs else float('nan'):.2e}")
    out["ch5"] = {"rows": rows, "batch_per_scenario_s": per_batch,
                  "scipy_per_scenario_s": per_scipy,
                  "note": "scipy on stable β only (subset); speedup = per-scenario time ratio; "
                          "the batch figure includes unstable β, which the kernel stops early"}
    out["ch5_speedup_vs_scipy"] = per_scipy / per_batch
