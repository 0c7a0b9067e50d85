"""Section ``scaling``: 10 → 1e5 scenarios of the full model (metrics only, chunks
bucketed by ratio), throughput and peak RSS, one ``worker.py`` subprocess per size."""

import worker
from suite import section


@section("scaling")
def run(ctx, out):
    rows = []
    print("\n== scaling (metrics only, chunked; one subprocess per size)")
    for n in ctx.scaling_sizes:
        r = worker.call("scaling", n, ctx.chunk, worker.SCALING_GRID)
        r["n"] = n
        rows.append(r)
        if "error" in r:
            print(f"  {n:>7}: failed: {r['error'][-300:]}")
            continue
        print(f"  {n:>7} scenarios: compile {r['compile_s']:.1f} s, run {r['run_s']:.1f} s, "
              f"{r['scenarios_per_s']:.1f} scn/s, {r['rhs_per_s']:.3g} RHS/s, steps mean "
              f"{r['steps_mean']:.0f} max {r['steps_max']}, peak RSS {r['peak_rss_gb']:.2f} GB")
    lo, hi = worker.SCALING_RATIOS
    out["scaling"] = {"rows": rows, "model": f"full, f/f_h log-uniform in [{lo:g}, {hi:g}] (Table 3.1 "
                      "set cycled), periods per worker.py SCALING_GRID, chunks bucketed by ratio"}
    big = [r for r in rows if r.get("n") == max(ctx.scaling_sizes) and "peak_rss_gb" in r]
    out["peak_rss_gb_1e5"] = big[0]["peak_rss_gb"] if big else float("nan")
    out["peak_rss_gb_1e5_n"] = max(ctx.scaling_sizes)
