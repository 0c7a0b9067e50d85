"""hydrajax benchmark suite (CPU).

    python benchmarks/run.py --out results.json [--smoke] [--only NAME ...]

Sections (``--only`` picks some): ch3 (Chapter 3 nominal grid against scipy and
the one-at-a-time loop), kernel (ns per right-hand-side evaluation against a
numba Tsit5 floor), lockstep (vmap lockstep waste, unsorted and bucketed),
scaling (10 → 1e5 scenarios, throughput and peak RSS, one subprocess per size),
shard (1, 2, 4 forced host devices with shard_map), sweep (``hydrajax run
sweeps/default.toml`` wall time), ray (the same run on a local Ray cluster
against the plain run), fit (leakage multi-start fit, 256 starts, against a
loop of single fits), ch5 (Chapter 5 β sweep against scipy).

Every speedup is a ratio of timings taken in the same run; the raw timings
sit beside it in the JSON, with the load average while the suite ran.
"""

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import jax  # noqa: E402
import numpy as np  # noqa: E402

import ch3  # noqa: E402

SECTIONS = ("ch3", "kernel", "lockstep", "levers", "saves", "scaling", "shard", "sweep", "ray", "fit",
            "ch5")
#: Tsit5 is FSAL: six new right-hand-side evaluations per step (accepted or not).
RHS_PER_STEP = 6


def now():
    return time.perf_counter()


class Ctx:
    """Configuration and shared state of one suite run."""

    def __init__(self, smoke):
        self.smoke = smoke
        if smoke:
            ch3.PERIODS = 3
            ch3.METRIC_PERIODS = 1
            self.sets = ch3.TABLE_3_1[:1]
            self.n_freq = 2
            self.subset_stride = 2
            self.scipy_methods = ("LSODA",)
            self.scaling_sizes = (10,)
            self.chunk = 2
            self.shard_devices = (1, 2)
            self.shard_batch = 8
        else:
            self.sets = ch3.TABLE_3_1
            self.n_freq = 48
            self.subset_stride = 20  # every 20th scenario: 24 of 480, all frequencies
            self.scipy_methods = ("RK45", "LSODA")
            self.scaling_sizes = (10, 100, 1000, 10_000, 100_000)
            self.chunk = 64
            self.shard_devices = (1, 2, 4)
            self.shard_batch = 512
        self.grid = None


# --- Chapter 3 grid -------------------------------------------------------------

def run_ch3(ctx, out):
    import jaxruns as jr

    t_start = now()
    sc = ch3.scenarios(ctx.n_freq, ctx.sets)
    n = len(sc["mass"])
    t0 = now()
    full, simple, ts = jr.stacked(sc)
    t_build = now() - t0
    st = jr.settings()
    timings = {"build_s": t_build}
    res = {}
    for name, stack in (("full", full), ("simple", simple)):
        t0 = now()
        compiled = jr.batch.lower(stack, ts, st).compile() if hasattr(jr.batch, "lower") else None
        timings[f"compile_{name}_s"] = now() - t0
        t0 = now()
        q, steps, status = jr.block(compiled(stack, ts, st) if compiled else jr.batch(stack, ts, st))
        timings[f"run_{name}_s"] = now() - t0
        res[name] = (np.asarray(q), np.asarray(steps), np.asarray(status))
    wall = now() - t_start
    e = ch3.e_inf(res["full"][0], res["simple"][0])
    ok = (res["full"][2] == 0) & (res["simple"][2] == 0)
    ctx.grid = dict(sc=sc, steps_full=res["full"][1], steps_simple=res["simple"][1], e_inf=e,
                    run_full_s=timings["run_full_s"], run_simple_s=timings["run_simple_s"],
                    ts=np.asarray(ts), q_full=res["full"][0])
    warm = timings["run_full_s"] + timings["run_simple_s"]
    per_scn = warm / n

    # Same-subset baselines: every k-th scenario (covers all sets, valves, frequencies).
    idx = np.arange(0, n, ctx.subset_stride)
    sub = ch3.subset(sc, idx)
    loop = loop_baseline(sub, jr, st)
    scipy_res = {m: scipy_baseline(sub, m) for m in ctx.scipy_methods}
    best = min(scipy_res, key=lambda m: scipy_res[m]["per_scenario_s"])
    e_sub = e[idx]
    for r in [loop] + list(scipy_res.values()):
        r["e_inf_max_rel_dev_vs_batch"] = float(np.max(np.abs(r["e_inf"] / e_sub - 1)))
        r["e_inf_within_1pct"] = bool(r["e_inf_max_rel_dev_vs_batch"] <= 0.01)
        r["e_inf"] = [float(x) for x in r["e_inf"]]
    out["ch3"] = {
        "n_scenarios": n, "models": ["full", "simplified"],
        "sets": [s[0] for s in ctx.sets], "n_freq": ctx.n_freq,
        "periods": ch3.PERIODS, "points_per_period": ch3.PER_PERIOD,
        "saved_points_per_lane": int(ts.shape[1]), "save_window_only": ch3.SAVE_WINDOW_ONLY,
        "rtol": ch3.RTOL, "atol": ch3.ATOL, "solver": "tsit5",
        "timings": timings,
        "all_success": bool(ok.all()),
        "steps_full": {"mean": float(res["full"][1].mean()), "max": int(res["full"][1].max())},
        "steps_simple": {"mean": float(res["simple"][1].mean()), "max": int(res["simple"][1].max())},
        "batch_per_scenario_s": per_scn,
        "subset": {"indices": idx.tolist(), "n": int(len(idx)),
                   "note": "slow baselines on every k-th grid scenario; speedups are per-scenario "
                           "time ratios, the batch figure from the whole grid"},
        "loop": loop, "scipy": scipy_res, "scipy_best_method": best,
        "e_inf": {"min": float(e.min()), "max": float(e.max())},
    }
    out["ch3_wall_s"] = wall
    out["ch3_speedup_vs_scipy"] = scipy_res[best]["per_scenario_s"] / per_scn
    out["ch3_speedup_vs_loop"] = loop["per_scenario_s"] / per_scn
    print(f"\n== Chapter 3 grid: {n} scenarios × (full + simplified), Tsit5 rtol {ch3.RTOL} "
          f"atol {ch3.ATOL}, {ch3.PERIODS} periods")
    print(f"  build {t_build:.1f} s | compile full {timings['compile_full_s']:.1f} s, simple "
          f"{timings['compile_simple_s']:.1f} s | run full {timings['run_full_s']:.1f} s, simple "
          f"{timings['run_simple_s']:.1f} s | wall {wall:.1f} s | all ok {ok.all()}")
    print(f"  {'method':<22}{'s/scenario':>12}{'speedup':>10}{'max |Δe_inf|/e_inf':>20}")
    print(f"  {'hydrajax batch':<22}{per_scn:12.4f}{1.0:10.1f}{0.0:20.2e}")
    print(f"  {'hydrajax loop':<22}{loop['per_scenario_s']:12.4f}"
          f"{loop['per_scenario_s'] / per_scn:10.1f}{loop['e_inf_max_rel_dev_vs_batch']:20.2e}")
    for m, r in scipy_res.items():
        print(f"  {'scipy ' + m:<22}{r['per_scenario_s']:12.4f}"
              f"{r['per_scenario_s'] / per_scn:10.1f}{r['e_inf_max_rel_dev_vs_batch']:20.2e}")


def loop_baseline(sub, jr, st):
    import jax.numpy as jnp

    full, simple = ch3.systems(sub)
    # Python-float leaves are static to eqx.filter_jit (one compile per value):
    # make every parameter an array so that one compile serves all scenarios.
    as_arrays = lambda s: jax.tree.map(lambda x: jnp.asarray(x) if isinstance(x, float) else x, s)  # noqa: E731
    full, simple = [as_arrays(s) for s in full], [as_arrays(s) for s in simple]
    ts = ch3.save_grid(sub["frequency"])
    t0 = now()
    jr.block(jr.single(full[0], ts[0], st))
    jr.block(jr.single(simple[0], ts[0], st))
    compile_s = now() - t0
    qf, qs, steps = [], [], []
    t0 = now()
    for f, s, t in zip(full, simple, ts):
        a = jr.block(jr.single(f, t, st))
        b = jr.block(jr.single(s, t, st))
        qf.append(np.asarray(a[0]))
        qs.append(np.asarray(b[0]))
        steps.append((int(a[1]), int(b[1])))
    run_s = now() - t0
    return {"compile_s": compile_s, "run_s": run_s, "per_scenario_s": run_s / len(full),
            "e_inf": ch3.e_inf(np.array(qf), np.array(qs)), "steps": steps}


def scipy_baseline(sub, method):
    from scipy.integrate import solve_ivp

    z0f = np.array([0, 0, (ch3.PS + ch3.PR) / 2, (ch3.PS + ch3.PR) / 2]) / ch3.full_scale()
    z0s = np.zeros(2)
    qf, qs, nfev, status = [], [], [], []
    t0 = now()
    for i in range(len(sub["mass"])):
        m, b, a, v, lap, f = (sub[k][i] for k in ("mass", "beta", "area", "vt", "lap", "frequency"))
        ts = ch3.time_grid(f)[0]
        keep = ts[-(ch3.METRIC_PERIODS * ch3.PER_PERIOD + 1):]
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
            "e_inf": ch3.e_inf(np.array(qf), np.array(qs)), "nfev": nfev, "status": status,
            "all_success": all(s == (0, 0) for s in status),
            "rhs": "plain numpy (benchmarks/ch3.py), P_L by scipy.optimize.brentq"}


# --- numba floor ------------------------------------------------------------------

def run_kernel(ctx, out):
    import numba_kernel as nk

    g = ctx.grid
    sc = g["sc"]
    n = len(sc["mass"])
    idx = np.arange(0, n, ctx.subset_stride)
    p0 = nk.params_of(sc, idx[0])
    t0 = now()
    nk.solve("full", p0, ch3.time_grid(sc["frequency"][idx[0]])[0])
    nk.solve("simple", p0, ch3.time_grid(sc["frequency"][idx[0]])[0])
    compile_s = now() - t0
    stats = {}
    for model in ("full", "simple"):
        nfev = steps = 0
        qs, own_steps = [], []
        t0 = now()
        for i in idx:
            ys, s, _, nf = nk.solve(model, nk.params_of(sc, i), ch3.time_grid(sc["frequency"][i])[0])
            nfev += nf
            steps += s
            own_steps.append(s)
            qs.append(ys)
        dt = now() - t0
        hj_steps = (g["steps_full"] if model == "full" else g["steps_simple"])
        stats[model] = {"run_s": dt, "rhs_evals": int(nfev), "steps": int(steps),
                        "ns_per_rhs": dt / nfev * 1e9,
                        "steps_rel_dev_vs_hydrajax_max": float(np.max(np.abs(
                            np.array(own_steps) / hj_steps[idx] - 1))),
                        "ys": qs}
    # e_inf from the numba solutions (matched-accuracy check)
    ts_all = ch3.time_grid(sc["frequency"][idx])
    w = ch3.METRIC_PERIODS * ch3.PER_PERIOD + 1
    qf = np.array([ch3.full_outputs(ts_all[k, -w:], stats["full"]["ys"][k][-w:] * ch3.full_scale(),
                                    sc["lap"][i], sc["frequency"][i]) for k, i in enumerate(idx)])
    qs = np.array([ch3.simple_outputs(ts_all[k, -w:], stats["simple"]["ys"][k][-w:] * ch3.simple_scale(),
                                      sc["area"][i], sc["lap"][i], sc["frequency"][i])
                   for k, i in enumerate(idx)])
    e = ch3.e_inf(qf, qs)
    for m in stats:
        del stats[m]["ys"]
    hj = {}
    for model, run_s, steps in (("full", g["run_full_s"], g["steps_full"]),
                                ("simple", g["run_simple_s"], g["steps_simple"])):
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
                     "numba_e_inf_max_rel_dev_vs_batch": float(np.max(np.abs(e / g["e_inf"][idx] - 1))),
                     "subset_indices": idx.tolist(),
                     "note": "hydrajax ns per RHS = warm batch run time / (Σ lane steps × 6) "
                             "('needed') or / (lanes × max steps × 6) ('executed'); numba: one "
                             "scenario at a time on one core"}
    out["rhs_ratio_vs_kernel"] = ratio["full"]
    print("\n== ns per RHS evaluation per scenario (hydrajax vmapped batch vs numba Tsit5)")
    for m in stats:
        print(f"  {m:<7} numba {stats[m]['ns_per_rhs']:8.0f} ns | hydrajax {hj[m]['ns_per_rhs_needed']:8.0f} "
              f"ns (needed), {hj[m]['ns_per_rhs_executed']:8.0f} ns (executed) | ratio "
              f"{ratio[m]:.1f} / {ratio_exec[m]:.1f} | steps dev {stats[m]['steps_rel_dev_vs_hydrajax_max']:.3f}")


# --- lockstep ------------------------------------------------------------------------

def waste(steps, chunk, order=None):
    s = steps if order is None else steps[order]
    executed = sum(len(c) * c.max() for c in np.array_split(s, max(1, math.ceil(len(s) / chunk))))
    return float(executed / s.sum())


def run_lockstep(ctx, out):
    import jaxruns as jr

    g = ctx.grid
    sc = g["sc"]
    res = {}
    for model in ("full", "simple"):
        steps = g[f"steps_{model}"]
        by_ratio = np.argsort(-sc["ratio"], kind="stable")[::-1]  # low f/f_h (dear) first
        by_steps = np.argsort(-steps, kind="stable")  # oracle: the measured cost
        res[model] = {"unsorted_one_batch": waste(steps, len(steps)),
                      f"unsorted_chunks_{ctx.chunk}": waste(steps, ctx.chunk),
                      f"by_ratio_chunks_{ctx.chunk}": waste(steps, ctx.chunk, by_ratio),
                      f"by_steps_chunks_{ctx.chunk}": waste(steps, ctx.chunk, by_steps),
                      "by_ratio_one_batch_per_ratio": waste(steps, len(ctx.sets) * 2, by_ratio)}
    out["lockstep"] = res
    out["lockstep_waste"] = res["full"][f"by_ratio_chunks_{ctx.chunk}"]
    out["lockstep_waste_unsorted"] = res["full"]["unsorted_one_batch"]
    print("\n== lockstep waste (Σ executed lane-steps / Σ needed)")
    for m in ("full", "simple"):
        print("  " + m + ": " + ", ".join(f"{k} {v:.3f}" for k, v in res[m].items()))
    if ctx.smoke:
        return
    # Timed: the full model bucketed by ratio in chunks vs the one unsorted batch.
    order = np.argsort(sc["ratio"], kind="stable")
    sub_sc = ch3.subset(sc, order)
    full, _ = ch3.systems(sub_sc)
    ts = ch3.save_grid(sub_sc["frequency"])
    st = jr.settings()
    import hydrajax as hj

    chunks = [(hj.stack(full[i:i + ctx.chunk]), ts[i:i + ctx.chunk])
              for i in range(0, len(full), ctx.chunk)]
    if len(chunks[-1][1]) != ctx.chunk:
        chunks = chunks[:-1]  # equal shapes only: one compile
    t0 = now()
    compiled = jr.batch.lower(chunks[0][0], chunks[0][1], st).compile()
    compile_s = now() - t0
    t0 = now()
    lanes = 0
    for s, t in chunks:
        jr.block(compiled(s, t, st))
        lanes += len(t)
    run_s = now() - t0
    per_bucketed = run_s / lanes
    per_unsorted = g["run_full_s"] / len(sc["mass"])
    res["timed_full"] = {"bucketed_chunk": ctx.chunk, "compile_s": compile_s, "run_s": run_s,
                         "lanes": lanes, "per_scenario_bucketed_s": per_bucketed,
                         "per_scenario_unsorted_batch_s": per_unsorted,
                         "speedup_bucketed": per_unsorted / per_bucketed}
    t = res["timed_full"]
    print(f"  full, timed: unsorted batch {t['per_scenario_unsorted_batch_s'] * 1e3:.1f} ms/scn, "
          f"bucketed chunks of {ctx.chunk} {t['per_scenario_bucketed_s'] * 1e3:.1f} ms/scn "
          f"({t['speedup_bucketed']:.2f}×)")


# --- levers not in the library -------------------------------------------------------

def run_levers(ctx, out):
    import jaxruns as jr
    import levers

    g = ctx.grid
    sc = g["sc"]
    _, simple, ts = jr.stacked(sc)
    cf = levers.wrap(simple)
    st = jr.settings()
    t0 = now()
    compiled = jr.batch.lower(cf, ts, st).compile()
    compile_s = now() - t0
    t0 = now()
    q, steps, status = jr.block(compiled(cf, ts, st))
    run_s = now() - t0
    # e_inf with the closed-form simplified model against the library's
    q_full = g["q_full"]
    e = ch3.e_inf(q_full, np.asarray(q))
    res = {"closed_form_load_pressure": {
        "compile_s": compile_s, "run_s": run_s, "library_run_s": g["run_simple_s"],
        "speedup_simplified_model": g["run_simple_s"] / run_s,
        "steps_mean": float(np.asarray(steps).mean()), "steps_max": int(np.asarray(steps).max()),
        "all_success": bool((np.asarray(status) == 0).all()),
        "e_inf_max_rel_dev_vs_library": float(np.max(np.abs(e / g["e_inf"] - 1))),
        "grid_warm_s_with_lever": g["run_full_s"] + run_s,
        "grid_warm_s_library": g["run_full_s"] + g["run_simple_s"]}}
    out["levers"] = res
    r = res["closed_form_load_pressure"]
    print(f"\n== lever: closed-form P_L for the simplified model: run {run_s:.1f} s vs library "
          f"{g['run_simple_s']:.1f} s ({r['speedup_simplified_model']:.1f}×), e_inf max rel dev "
          f"{r['e_inf_max_rel_dev_vs_library']:.1e}; grid warm {r['grid_warm_s_with_lever']:.1f} s "
          f"vs {r['grid_warm_s_library']:.1f} s")


def run_saves(ctx, out):
    """Per-step cost against the number of saved points (full model, same lanes)."""
    import jaxruns as jr

    if ctx.smoke:
        out["saves"] = {"skipped": "not in --smoke"}
        return
    sc = ch3.scenarios(48, ch3.TABLE_3_1[:1], laps=(0.1 * ch3.L,))
    sc = ch3.subset(sc, np.repeat(np.arange(24, 48), 8))  # 192 lanes, f/f_h in [0.15, 1]
    st = jr.settings()
    keep = ch3.PER_PERIOD
    rows = []
    print("\n== cost of saved points under vmap (full model, 192 lanes)")
    keep_window = ch3.SAVE_WINDOW_ONLY
    try:
        # whole grid at 200, 20, 2 points per period; then the metric window only
        for ppp, window in ((200, False), (20, False), (2, False), (200, True)):
            ch3.PER_PERIOD, ch3.SAVE_WINDOW_ONLY = ppp, window
            full, _, ts = jr.stacked(sc)
            c = jr.batch.lower(full, ts, st).compile()
            jr.block(c(full, ts, st))
            t0 = now()
            r = jr.block(c(full, ts, st))
            dt = now() - t0
            steps = np.asarray(r[1])
            ns = dt / (steps.max() * len(steps) * RHS_PER_STEP) * 1e9
            rows.append({"save_points": int(ts.shape[1]), "window_only": window, "run_s": dt,
                         "lanes": len(steps), "max_steps": int(steps.max()),
                         "steps_sum": int(steps.sum()), "ns_per_executed_lane_rhs": ns})
            print(f"  {ts.shape[1]:>5} save points{' (window)' if window else ''}: {dt:.2f} s, "
                  f"{ns:.0f} ns per executed lane-RHS, Σ steps {int(steps.sum())}")
    finally:
        ch3.PER_PERIOD, ch3.SAVE_WINDOW_ONLY = keep, keep_window
    out["saves"] = rows


# --- subprocess sections ---------------------------------------------------------------

def _worker(args, env_extra=None, timeout=3000):
    env = dict(os.environ)
    env.update(env_extra or {})
    cmd = [sys.executable, str(HERE / "worker.py")] + [str(a) for a in args]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def run_scaling(ctx, out):
    rows = []
    print("\n== scaling (metrics only, chunked; one subprocess per size)")
    for n in ctx.scaling_sizes:
        r = _worker(["scaling", n, ctx.chunk, int(ctx.smoke)])
        r["n"] = n
        rows.append(r)
        if "error" in r:
            print(f"  {n:>7}: failed: {r['error'][-300:]}")
            continue
        print(f"  {n:>7} scenarios: compile {r['compile_s']:.1f} s, run {r['run_s']:.1f} s, "
              f"{r['scenarios_per_s']:.1f} scn/s, {r['rhs_per_s']:.3g} RHS/s, steps mean "
              f"{r['steps_mean']:.0f} max {r['steps_max']}, peak RSS {r['peak_rss_gb']:.2f} GB")
    out["scaling"] = {"rows": rows, "model": "full, f/f_h log-uniform in [0.02, 1] (Table 3.1 set "
                      "cycled), periods per worker.py SCALING_PERIODS, chunks bucketed by ratio"}
    big = [r for r in rows if r.get("n") == max(ctx.scaling_sizes) and "peak_rss_gb" in r]
    out["peak_rss_gb_1e5"] = big[0]["peak_rss_gb"] if big else float("nan")
    out["peak_rss_gb_1e5_n"] = max(ctx.scaling_sizes)


def run_shard(ctx, out):
    if ctx.smoke:
        out["shard"] = {"skipped": "not in --smoke"}
        return
    rows = []
    print("\n== shard_map over forced host devices (same batch)")
    for d in ctx.shard_devices:
        r = _worker(["shard", d, ctx.shard_batch, int(ctx.smoke)],
                    {"XLA_FLAGS": f"--xla_force_host_platform_device_count={d}"})
        r["devices"] = d
        rows.append(r)
        if "error" in r:
            print(f"  {d} devices: failed {r['error'][-300:]}")
        else:
            print(f"  {d} devices: compile {r['compile_s']:.1f} s, run {r['run_s']:.2f} s")
    base = rows[0].get("run_s")
    for r in rows:
        if base and "run_s" in r:
            r["speedup_vs_1"] = base / r["run_s"]
    out["shard"] = rows


def run_sweep_cli(ctx, out):
    if ctx.smoke:
        out["sweep_cli"] = {"skipped": "not in --smoke"}
        return
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "hydrajax.faces.cli", "run", str(HERE.parent / "sweeps/default.toml"),
               "--out", d + "/res"]
        t0 = now()
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=3000)
        wall = now() - t0
        summ = Path(d + "/res/summary.json")
        s = json.loads(summ.read_text()) if summ.exists() else None
    out["sweep_cli"] = {"command": "hydrajax run sweeps/default.toml", "rc": p.returncode,
                        "wall_s": wall, "summary_wall_time_s": s and s.get("wall_time_s"),
                        "n_scenarios": s and s.get("n_scenarios"),
                        "stderr_tail": p.stderr[-500:] if p.returncode else ""}
    print(f"\n== hydrajax run sweeps/default.toml: rc {p.returncode}, wall {wall:.1f} s, "
          f"engine {s and s.get('wall_time_s')}")


def run_ray(ctx, out):
    import raybench

    raybench.run(ctx, out)


def run_fit(ctx, out):
    import fitbench

    fitbench.run(ctx, out)


def run_ch5(ctx, out):
    import ch5bench

    if ctx.smoke:
        out["ch5"] = {"skipped": "not in --smoke"}
        out["ch5_speedup_vs_scipy"] = None
        return

    out.update(ch5bench.run(ctx))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results.json")
    ap.add_argument("--smoke", action="store_true", help="tiny grid, seconds (CI)")
    ap.add_argument("--only", nargs="*", choices=SECTIONS, help="run only these sections")
    args = ap.parse_args()
    ctx = Ctx(args.smoke)
    only = set(args.only or SECTIONS)
    if only & {"kernel", "lockstep", "levers"}:
        only.add("ch3")
    out = {"smoke": args.smoke, "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                                            "jax": jax.__version__,
                                            "loadavg_start": os.getloadavg()}}
    t0 = now()
    for name in SECTIONS:
        if name in only:
            try:
                globals()["run_" + ("sweep_cli" if name == "sweep" else name)](ctx, out)
            except Exception as err:  # keep the other sections' results
                import traceback

                traceback.print_exc()
                out.setdefault("errors", {})[name] = f"{type(err).__name__}: {err}"
            Path(args.out).write_text(json.dumps(out, indent=1, default=_plain) + "\n")
    out["machine"]["loadavg_end"] = os.getloadavg()
    out["suite_wall_s"] = now() - t0
    Path(args.out).write_text(json.dumps(out, indent=1, default=_plain) + "\n")
    print(f"\nwrote {args.out} ({out['suite_wall_s']:.0f} s, load {out['machine']['loadavg_end']})")


def _plain(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


if __name__ == "__main__":
    main()
