"""Section ``kernel``: ns per right-hand-side evaluation of the ch3 section's batch
against a numba Tsit5 kernel (one scenario at a time on one core), on the same
subset of the grid, with the same step-size rule (matched steps and e_∞)."""

from time import perf_counter as now

import numpy as np

import ch3
from jaxruns import RHS_PER_STEP
from suite import section


@section("kernel", needs=("ch3",))
def run(ctx, out):
    import numba_kernel as nk  # numba: optional (the bench extra)

    g = ctx.nominal()
    grid = ctx.grid
    sc = g.sc
    n = len(sc["mass"])
    idx = np.arange(0, n, ctx.subset_stride)
    p0 = nk.params_of(sc, idx[0])
    t0 = now()
    nk.solve("full", p0, ch3.time_grid(sc["frequency"][idx[0]], grid)[0])
    nk.solve("simple", p0, ch3.time_grid(sc["frequency"][idx[0]], grid)[0])
    compile_s = now() - t0
    stats = {}
    for model in ("full", "simple"):
        nfev = steps = 0
        qs, own_steps = [], []
        t0 = now()
        for i in idx:
            ys, s, _, nf = nk.solve(model, nk.params_of(sc, i),
                                    ch3.time_grid(sc["frequency"][i], grid)[0])
            nfev += nf
            steps += s
            own_steps.append(s)
            qs.append(ys)
        dt = now() - t0
        hj_steps = (g.steps_full if model == "full" else g.steps_simple)
        stats[model] = {"run_s": dt, "rhs_evals": int(nfev), "steps": int(steps),
                        "ns_per_rhs": dt / nfev * 1e9,
                        "steps_rel_dev_vs_hydrajax_max": float(np.max(np.abs(
                            np.array(own_steps) / hj_steps[idx] - 1))),
                        "ys": qs}
    # e_inf from the numba solutions (matched-accuracy check)
    ts_all = ch3.time_grid(sc["frequency"][idx], grid)
    w = grid.window_points
    qf = np.array([ch3.full_outputs(ts_all[k, -w:], stats["full"]["ys"][k][-w:] * ch3.full_scale(),
                                    sc["lap"][i], sc["frequency"][i]) for k, i in enumerate(idx)])
    qs = np.array([ch3.simple_outputs(ts_all[k, -w:], stats["simple"]["ys"][k][-w:] * ch3.simple_scale(),
                                      sc["area"][i], sc["lap"][i], sc["frequency"][i])
                   for k, i in enumerate(idx)])
    e = ch3.e_inf(qf, qs, grid)
    for m in stats:
        del stats[m]["ys"]
    hj = {}
    for model, run_s, steps in (("full", g.run_full_s, g.steps_full),
                                ("simple", g.run_simple_s, g.steps_simple)):
        useful = steps.sum() * RHS_PER_STEP
        executed = steps.max() * len(steps) * RHS_PER_STEP
        hj[model] = {"run_s": run_s, "rhs_evals_needed": int(useful),
                     "rhs_evals_executed": int(executed),
                     "ns_per_rhs_needed": run_s / useful * 1e9,
                     "ns_per_rhs_executed": run_s / executed * 1e9}
    ratio = {m: hj[m]["ns_per_rhs_needed"] / stats[m]["ns_per_rhs"] for m in stats}
    ratio_exec = {m: hj[m]["ns_per_rhs_executed"] / stats[m]["ns_per_rhs"] for m in stats}
    out["kernel"] = {"numba": stats, "numba_compile_s": compile_s, "hydrajax_batch": hj,
                     "ratio_needed": ratio, "ratio_executed": ratio_exec,
                     "numba_e_inf_max_rel_dev_vs_batch": float(np.max(np.abs(e / g.e_inf[idx] - 1))),
                     "subset_indices": idx.tolist(),
                     "note": "hydrajax ns per RHS = warm batch run time / (Σ lane steps × 6) "
                             "('needed') or / (lanes × max steps × 6) ('executed'); numba: one "
                             "scenario at a time on one core"}
    out["rhs_ratio_vs_kernel"] = ratio["full"]
    # per scenario, both models: the batch on the engine's default devices against numba
    # on one core (same subset for numba, whole grid for the batch)
    numba_per_scenario = sum(stats[m]["run_s"] for m in stats) / len(idx)
    out["kernel"]["numba_per_scenario_s"] = numba_per_scenario
    out["ch3_batch_vs_numba"] = out["ch3"]["batch_default_devices_per_scenario_s"] / numba_per_scenario
    print("\n== ns per RHS evaluation per scenario (hydrajax vmapped batch vs numba Tsit5)")
    for m in stats:
        print(f"  {m:<7} numba {stats[m]['ns_per_rhs']:8.0f} ns | hydrajax {hj[m]['ns_per_rhs_needed']:8.0f} "
              f"ns (needed), {hj[m]['ns_per_rhs_executed']:8.0f} ns (executed) | ratio "
              f"{ratio[m]:.1f} / {ratio_exec[m]:.1f} | steps dev {stats[m]['steps_rel_dev_vs_hydrajax_max']:.3f}")
    print(f"  per scenario (both models): batch on {out['ch3']['devices']} device(s) "
          f"{out['ch3']['batch_default_devices_per_scenario_s'] * 1e3:.1f} ms, numba on one core "
          f"{numba_per_scenario * 1e3:.1f} ms: ratio {out['ch3_batch_vs_numba']:.2f}")
