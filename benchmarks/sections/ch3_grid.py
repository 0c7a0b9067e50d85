"""Section ``ch3``: the Chapter 3 nominal grid (Table 3.1 × ε = ±0.1 L × f/f_h), full
and simplified models in one batch each, against the jitted one-at-a-time loop and
scipy ``solve_ivp`` on a plain-numpy right-hand side (same subset, matched e_∞).

Leaves the grid run in ``ctx.grid_run`` for the kernel, lockstep and levers sections.
"""

from time import perf_counter as now

import jax
import numpy as np

import ch3
import jaxruns as jr
from suite import GridRun, section


@section("ch3")
def run(ctx, out):
    grid = ctx.grid
    t_start = now()
    sc = ch3.scenarios(ctx.n_freq, ctx.sets)
    n = len(sc["mass"])
    t0 = now()
    full, simple, ts = jr.stacked(sc, grid)
    t_build = now() - t0
    st = jr.settings()
    timings = {"build_s": t_build}
    res = {}
    for name, stack in (("full", full), ("simple", simple)):
        t0 = now()
        compiled = jr.batch.lower(stack, ts, st, grid).compile()
        timings[f"compile_{name}_s"] = now() - t0
        t0 = now()
        q, steps, status = jr.block(compiled(stack, ts, st, grid))
        timings[f"run_{name}_s"] = now() - t0
        res[name] = (np.asarray(q), np.asarray(steps), np.asarray(status))
    one_device_wall = now() - t_start
    e = ch3.e_inf(res["full"][0], res["simple"][0], grid)
    # the same batches with the engine's default devices (shard_map over one CPU device per
    # core); the wall time the issue's target reads: build + compile + run on them
    devices = jax.devices()
    if len(devices) > 1 and n % len(devices) == 0 and not ctx.smoke:  # (not in --smoke: the
        # engine's tests cover sharding; the smoke run checks the suite, in seconds)
        for name, stack in (("full", full), ("simple", simple)):
            t0 = now()
            fn, arrays = jr.sharded_batch(stack, ts, st, grid, devices)
            compiled = fn.lower(arrays, ts).compile()
            timings[f"compile_{name}_sharded_s"] = now() - t0
            t0 = now()
            q, steps, status = jr.block(compiled(arrays, ts))
            timings[f"run_{name}_sharded_s"] = now() - t0
            if not np.array_equal(np.asarray(q), res[name][0], equal_nan=True):
                raise RuntimeError(f"the sharded {name} batch differs from the one-device batch")
        sharded_run = timings["run_full_sharded_s"] + timings["run_simple_sharded_s"]
        wall = t_build + sum(timings[f"compile_{m}_sharded_s"] for m in ("full", "simple")) + sharded_run
    else:
        sharded_run, wall = None, one_device_wall
    ok = (res["full"][2] == 0) & (res["simple"][2] == 0)
    ctx.grid_run = GridRun(sc=sc, steps_full=res["full"][1], steps_simple=res["simple"][1],
                           e_inf=e, run_full_s=timings["run_full_s"],
                           run_simple_s=timings["run_simple_s"], q_full=res["full"][0])
    warm = timings["run_full_s"] + timings["run_simple_s"]
    per_scn = warm / n

    # Same-subset baselines: every k-th scenario (covers all sets, valves, frequencies).
    idx = np.arange(0, n, ctx.subset_stride)
    sub = ch3.subset(sc, idx)
    loop = loop_baseline(sub, st, grid)
    scipy_res = {m: scipy_baseline(sub, m, grid) for m in ctx.scipy_methods}
    best = min(scipy_res, key=lambda m: scipy_res[m]["per_scenario_s"])
    e_sub = e[idx]
    for r in [loop] + list(scipy_res.values()):
        r["e_inf_max_rel_dev_vs_batch"] = float(np.max(np.abs(r["e_inf"] / e_sub - 1)))
        r["e_inf_within_1pct"] = bool(r["e_inf_max_rel_dev_vs_batch"] <= 0.01)
        r["e_inf"] = [float(x) for x in r["e_inf"]]
    out["ch3"] = {
        "n_scenarios": n, "models": ["full", "simplified"],
        "sets": [s[0] for s in ctx.sets], "n_freq": ctx.n_freq,
        "periods": grid.periods, "points_per_period": grid.per_period,
        "saved_points_per_lane": int(ts.shape[1]), "save_window_only": grid.save_window_only,
        "rtol": ch3.RTOL, "atol": ch3.ATOL, "solver": "tsit5",
        "timings": timings,
        "all_success": bool(ok.all()),
        "steps_full": {"mean": float(res["full"][1].mean()), "max": int(res["full"][1].max())},
        "steps_simple": {"mean": float(res["simple"][1].mean()), "max": int(res["simple"][1].max())},
        "batch_per_scenario_s": per_scn,
        "devices": len(devices),
        "batch_default_devices_per_scenario_s": (sharded_run or warm) / n,
        "subset": {"indices": idx.tolist(), "n": int(len(idx)),
                   "note": "slow baselines on every k-th grid scenario; speedups are per-scenario "
                           "time ratios, the batch figure from the whole grid"},
        "loop": loop, "scipy": scipy_res, "scipy_best_method": best,
        "e_inf": {"min": float(e.min()), "max": float(e.max())},
    }
    out["ch3_wall_s"] = wall
    out["ch3_wall_one_device_s"] = one_device_wall
    out["ch3_speedup_vs_scipy"] = scipy_res[best]["per_scenario_s"] / per_scn
    out["ch3_speedup_vs_loop"] = loop["per_scenario_s"] / per_scn
    print(f"\n== Chapter 3 grid: {n} scenarios × (full + simplified), Tsit5 rtol {ch3.RTOL} "
          f"atol {ch3.ATOL}, {grid.periods} periods")
    print(f"  build {t_build:.1f} s | compile full {timings['compile_full_s']:.1f} s, simple "
          f"{timings['compile_simple_s']:.1f} s | run full {timings['run_full_s']:.1f} s, simple "
          f"{timings['run_simple_s']:.1f} s | wall {one_device_wall:.1f} s | all ok {ok.all()}")
    if sharded_run is not None:
        print(f"  on {len(devices)} devices: compile full {timings['compile_full_sharded_s']:.1f} s, "
              f"simple {timings['compile_simple_sharded_s']:.1f} s | run {sharded_run:.1f} s | "
              f"wall {wall:.1f} s (identical Q_L)")
    print(f"  {'method':<22}{'s/scenario':>12}{'speedup':>10}{'max |Δe_inf|/e_inf':>20}")
    print(f"  {'hydrajax batch':<22}{per_scn:12.4f}{1.0:10.1f}{0.0:20.2e}")
    print(f"  {'hydrajax loop':<22}{loop['per_scenario_s']:12.4f}"
          f"{loop['per_scenario_s'] / per_scn:10.1f}{loop['e_inf_max_rel_dev_vs_batch']:20.2e}")
    for m, r in scipy_res.items():
        print(f"  {'scipy ' + m:<22}{r['per_scenario_s']:12.4f}"
              f"{r['per_scenario_s'] / per_scn:10.1f}{r['e_inf_max_rel_dev_vs_batch']:20.2e}")


def loop_baseline(sub, st, grid):
    """The jitted ``simulate`` over the rows ``sub``, one scenario at a time."""
    full, simple = ch3.systems(sub)
    # one compilation serves all scenarios (see jaxruns.as_arrays)
    full, simple = [jr.as_arrays(s) for s in full], [jr.as_arrays(s) for s in simple]
    ts = ch3.save_grid(sub["frequency"], grid)
    t0 = now()
    jr.block(jr.single(full[0], ts[0], st, grid))
    jr.block(jr.single(simple[0], ts[0], st, grid))
    compile_s = now() - t0
    qf, qs, steps = [], [], []
    t0 = now()
    for f, s, t in zip(full, simple, ts):
        a = jr.block(jr.single(f, t, st, grid))
        b = jr.block(jr.single(s, t, st, grid))
        qf.append(np.asarray(a[0]))
        qs.append(np.asarray(b[0]))
        steps.append((int(a[1]), int(b[1])))
    run_s = now() - t0
    return {"compile_s": compile_s, "run_s": run_s, "per_scenario_s": run_s / len(full),
            "e_inf": ch3.e_inf(np.array(qf), np.array(qs), grid), "steps": steps}


def scipy_baseline(sub, method, grid):
    """scipy ``solve_ivp`` with ``method`` on the plain-numpy right-hand sides of ``ch3``."""
    from scipy.integrate import solve_ivp  # scipy: optional (the bench extra)

    z0f = np.array([0, 0, (ch3.PS + ch3.PR) / 2, (ch3.PS + ch3.PR) / 2]) / ch3.full_scale()
    z0s = np.zeros(2)
    qf, qs, nfev, status = [], [], [], []
    t0 = now()
    for i in range(len(sub["mass"])):
        m, b, a, v, lap, f = (sub[k][i] for k in ("mass", "beta", "area", "vt", "lap", "frequency"))
        ts = ch3.time_grid(f, grid)[0]
        keep = ts[-grid.window_points:]
        # f(t0, y0) = 0 (spool at null, balanced chambers; an overlapped spool keeps
        # it 0 for a while): without a step cap LSODA's error estimate stays 0 and
        # it leaps over the input. A cap of 1/20 period does not bind otherwise.
        opts = dict(method=method, t_eval=keep, rtol=ch3.RTOL, atol=ch3.ATOL, first_step=1e-4 / f,
                    max_step=0.05 / f)
        sf = solve_ivp(ch3.full_rhs_factory(m, b, a, v, lap, f), (0, ts[-1]), z0f, **opts)
        ss = solve_ivp(ch3.simple_rhs_factory(m, a, lap, f), (0, ts[-1]), z0s, **opts)
        qf.append(ch3.full_outputs(keep, (sf.y.T * ch3.full_scale()), lap, f))
        qs.append(ch3.simple_outputs(keep, (ss.y.T * ch3.simple_scale()), a, lap, f))
        nfev.append((int(sf.nfev), int(ss.nfev)))
        status.append((int(sf.status), int(ss.status)))
    run_s = now() - t0
    return {"run_s": run_s, "per_scenario_s": run_s / len(sub["mass"]),
            "e_inf": ch3.e_inf(np.array(qf), np.array(qs), grid), "nfev": nfev, "status": status,
            "all_success": all(s == (0, 0) for s in status),
            "rhs": "plain numpy (benchmarks/ch3.py), P_L by scipy.optimize.brentq"}
