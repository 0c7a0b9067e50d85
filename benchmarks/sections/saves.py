"""Section ``saves``: per-step cost of the full model under vmap against the number of
saved points (192 lanes, the same lanes each time; not in ``--smoke``)."""

from dataclasses import replace
from time import perf_counter as now

import numpy as np

import ch3
import jaxruns as jr
from suite import section

#: (points per period, save the metric window only): the whole grid at 200, 20 and
#: 2 points per period, then the metric window only at 200.
LAYOUTS = ((200, False), (20, False), (2, False), (200, True))


@section("saves")
def run(ctx, out):
    if ctx.smoke:
        out["saves"] = {"skipped": "not in --smoke"}
        return
    sc = ch3.scenarios(48, ch3.TABLE_3_1[:1], laps=(0.1 * ch3.L,))
    sc = ch3.subset(sc, np.repeat(np.arange(24, 48), 8))  # 192 lanes, f/f_h in [0.15, 1]
    st = jr.settings()
    rows = []
    print("\n== cost of saved points under vmap (full model, 192 lanes)")
    for ppp, window in LAYOUTS:
        grid = replace(ctx.grid, per_period=ppp, save_window_only=window)
        full, _, ts = jr.stacked(sc, grid)
        c = jr.batch.lower(full, ts, st, grid).compile()
        jr.block(c(full, ts, st, grid))
        t0 = now()
        r = jr.block(c(full, ts, st, grid))
        dt = now() - t0
        steps = np.asarray(r[1])
        ns = dt / (steps.max() * len(steps) * jr.RHS_PER_STEP) * 1e9
        rows.append({"save_points": int(ts.shape[1]), "window_only": window, "run_s": dt,
                     "lanes": len(steps), "max_steps": int(steps.max()),
                     "steps_sum": int(steps.sum()), "ns_per_executed_lane_rhs": ns})
        print(f"  {ts.shape[1]:>5} save points{' (window)' if window else ''}: {dt:.2f} s, "
              f"{ns:.0f} ns per executed lane-RHS, Σ steps {int(steps.sum())}")
    out["saves"] = rows
