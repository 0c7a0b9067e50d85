"""Section ``lockstep``: vmap lockstep waste (Σ lane-steps executed / Σ needed) of the
ch3 section's grid, unsorted and bucketed by f/f_h, from its per-lane step counts;
outside ``--smoke`` also the full model timed in sorted chunks against the one
unsorted batch."""

import math
from time import perf_counter as now

import numpy as np

import hydrajax as hj

import ch3
import jaxruns as jr
from suite import section


def waste(steps, chunk, order=None):
    """Σ executed / Σ needed lane-steps of ``steps`` run in chunks of ``chunk`` lanes
    (in ``order``), each chunk as long as its slowest lane."""
    s = steps if order is None else steps[order]
    executed = sum(len(c) * c.max() for c in np.array_split(s, max(1, math.ceil(len(s) / chunk))))
    return float(executed / s.sum())


@section("lockstep", needs=("ch3",))
def run(ctx, out):
    g = ctx.nominal()
    sc = g.sc
    res = {}
    for model in ("full", "simple"):
        steps = g.steps_full if model == "full" else g.steps_simple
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
    grid = ctx.grid
    order = np.argsort(sc["ratio"], kind="stable")
    sub_sc = ch3.subset(sc, order)
    full, _ = ch3.systems(sub_sc)
    ts = ch3.save_grid(sub_sc["frequency"], grid)
    st = jr.settings()
    chunks = [(hj.stack(full[i:i + ctx.chunk]), ts[i:i + ctx.chunk])
              for i in range(0, len(full), ctx.chunk)]
    if len(chunks[-1][1]) != ctx.chunk:
        chunks = chunks[:-1]  # equal shapes only: one compile
    t0 = now()
    compiled = jr.batch.lower(chunks[0][0], chunks[0][1], st, grid).compile()
    compile_s = now() - t0
    t0 = now()
    lanes = 0
    for s, t in chunks:
        jr.block(compiled(s, t, st, grid))
        lanes += len(t)
    run_s = now() - t0
    per_bucketed = run_s / lanes
    per_unsorted = g.run_full_s / len(sc["mass"])
    res["timed_full"] = {"bucketed_chunk": ctx.chunk, "compile_s": compile_s, "run_s": run_s,
                         "lanes": lanes, "per_scenario_bucketed_s": per_bucketed,
                         "per_scenario_unsorted_batch_s": per_unsorted,
                         "speedup_bucketed": per_unsorted / per_bucketed}
    t = res["timed_full"]
    print(f"  full, timed: unsorted batch {t['per_scenario_unsorted_batch_s'] * 1e3:.1f} ms/scn, "
          f"bucketed chunks of {ctx.chunk} {t['per_scenario_bucketed_s'] * 1e3:.1f} ms/scn "
          f"({t['speedup_bucketed']:.2f}×)")
