"""Per-lane step cost against the batch size, and compile counts of the loop.

    python benchmarks/batchsize.py --out batchsize.json [--smoke]

The Chapter 3 grid (480 scenarios, full and simplified models, metric window
saved) run in chunks of 1, 8, 64 and 480 lanes, sorted by f/f_h (as the sweep
engine orders them) and, for 64 and 480, unsorted (grid order); the last chunk
is padded by repetition, as in the engine. For each: ns per *needed* lane-step
(run time / Σ steps of the scenarios; what a scenario costs, per step it
needs), ns per *executed* lane-step (run time / Σ over chunks of lanes × the
chunk's most steps) and the lockstep waste (executed / needed). The same
per-step figures for the jitted one-scenario ``simulate`` in a Python loop
(no vmap) on every 4th scenario. Two rounds, interleaved; the best of each.

Also counts XLA compilations of the one-at-a-time loop: with systems built
from Python floats (static leaves under ``eqx.filter_jit``) and with the same
systems' leaves made arrays.
"""

import argparse
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import hydrajax as hj
from hydrajax.io.json_files import write_json

import ch3
import jaxruns as jr

_COMPILES = [0]


def _listener(event, duration, **kwargs):
    if event == "/jax/core/compile/backend_compile_duration":
        _COMPILES[0] += 1


jax.monitoring.register_event_duration_secs_listener(_listener)


def compiles():
    return _COMPILES[0]


def chunked(systems, ts, order, size):
    """(stacked chunk, ts chunk, lane indices, n real lanes) in ``order``, last chunk padded."""
    out = []
    for k in range(math.ceil(len(order) / size)):
        idx = order[k * size:(k + 1) * size]
        real = len(idx)
        idx = np.concatenate([idx, np.full(size - real, idx[-1])])
        out.append((hj.stack([systems[i] for i in idx]), jnp.asarray(ts[idx]), idx, real))
    return out


def run_chunks(compiled, chunks, st, grid):
    t0 = time.perf_counter()
    executed = 0
    steps = {}
    for stack, ts, idx, real in chunks:
        _, s, status = jr.block(compiled(stack, ts, st, grid))
        s = np.asarray(s)
        executed += len(idx) * int(s.max())
        for i, n in zip(idx[:real], s[:real]):
            steps[int(i)] = int(n)
    return time.perf_counter() - t0, executed, steps


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="batchsize.json")
    ap.add_argument("--smoke", action="store_true")
    args = ap.parse_args()
    if args.smoke:
        grid = ch3.Grid(periods=3, metric_periods=1)
        sc = ch3.scenarios(4, ch3.TABLE_3_1[:1])
        sizes, rounds, loop_stride = (1, 4), 1, 2
    else:
        grid = ch3.GRID
        sc = ch3.scenarios(48)
        sizes, rounds, loop_stride = (1, 8, 64, 480), 2, 4
    n = len(sc["mass"])
    st = jr.settings()
    full, simple = ch3.systems(sc)
    ts = ch3.save_grid(sc["frequency"], grid)
    sorted_order = np.argsort(sc["ratio"], kind="stable")
    grid_order = np.arange(n)
    configs = [(s, "sorted") for s in sizes] + [(s, "unsorted") for s in sizes if s >= 64]
    out = {"n": n, "saved_points": int(ts.shape[1]), "loadavg_start": os.getloadavg(),
           "models": {}}
    for model, systems in (("full", full), ("simple", simple)):
        prepared = {}
        for size, kind in configs:
            chunks = chunked(systems, ts, sorted_order if kind == "sorted" else grid_order, size)
            t0 = time.perf_counter()
            compiled = jr.batch.lower(chunks[0][0], chunks[0][1], st, grid).compile()
            prepared[(size, kind)] = (compiled, chunks, time.perf_counter() - t0)
        arrays = [jr.as_arrays(s) for s in systems]
        loop_idx = np.arange(0, n, loop_stride)
        jr.block(jr.single(arrays[0], jnp.asarray(ts[0]), st, grid))
        best, loop_best = {}, None
        for _ in range(rounds):
            for key, (compiled, chunks, _) in prepared.items():
                dt, executed, steps = run_chunks(compiled, chunks, st, grid)
                if dt < best.get(key, (math.inf,))[0]:
                    best[key] = (dt, executed, steps)
            t0 = time.perf_counter()
            loop_steps = 0
            for i in loop_idx:
                r = jr.block(jr.single(arrays[i], jnp.asarray(ts[i]), st, grid))
                loop_steps += int(r[1])
            dt = time.perf_counter() - t0
            loop_best = dt if loop_best is None else min(loop_best, dt)
        rows = []
        for (size, kind), (dt, executed, steps) in best.items():
            # a lane's steps can differ with its batch-mates at the rounding level
            # (the simplified model's root): each layout against its own steps
            needed = sum(steps.values())
            rows.append({"batch": size, "order": kind, "run_s": dt, "steps_sum": needed,
                         "compile_s": prepared[(size, kind)][2],
                         "ns_per_needed_lane_step": dt / needed * 1e9,
                         "ns_per_executed_lane_step": dt / executed * 1e9,
                         "waste": executed / needed, "per_scenario_ms": dt / n * 1e3})
        loop_ns = loop_best / loop_steps * 1e9
        for r in rows:
            r["loop_over_batch_per_scenario"] = loop_ns / r["ns_per_needed_lane_step"]
        out["models"][model] = {"rows": rows, "loop": {
            "scenarios": int(len(loop_idx)), "run_s": loop_best, "steps": loop_steps,
            "ns_per_step": loop_ns,
            "per_scenario_ms_estimated_on_grid": loop_ns * needed / n / 1e6},
            "steps_sum_spread": [min(r["steps_sum"] for r in rows), max(r["steps_sum"] for r in rows)]}
        print(f"\n== {model}: per-lane step cost against batch size ({n} scenarios, "
              f"{ts.shape[1]} saved points, load {os.getloadavg()[0]:.1f})")
        print(f"  {'batch':>6} {'order':>9} {'ns/needed':>10} {'ns/executed':>12} {'waste':>6} "
              f"{'ms/scn':>7} {'loop/batch':>10}")
        for r in rows:
            print(f"  {r['batch']:>6} {r['order']:>9} {r['ns_per_needed_lane_step']:10.0f} "
                  f"{r['ns_per_executed_lane_step']:12.0f} {r['waste']:6.2f} {r['per_scenario_ms']:7.2f} "
                  f"{r['loop_over_batch_per_scenario']:10.2f}")
        print(f"  loop (jitted simulate, no vmap): {loop_ns:.0f} ns per step")

    # Compilations of the one-at-a-time loop: Python-float systems against arrays.
    k = min(3, n)
    c0 = compiles()
    for s in full[:k]:
        jr.block(jr.single(s, jnp.asarray(ts[0]), st, grid))
    c_float = compiles() - c0
    c0 = compiles()
    for s in full[:k]:
        jr.block(jr.single(jr.as_arrays(s), jnp.asarray(ts[0]), st, grid))
    c_array = compiles() - c0
    out["loop_compiles"] = {"scenarios": k, "python_float_leaves": c_float, "array_leaves": c_array}
    print(f"\n  compilations over {k} loop calls: Python-float leaves {c_float}, array leaves {c_array}")
    out["loadavg_end"] = os.getloadavg()
    write_json(args.out, out)


if __name__ == "__main__":
    main()
