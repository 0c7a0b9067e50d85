"""Section ``shard``: one batch of scenarios split with ``shard_map`` over 1, 2, 4
forced host devices, one ``worker.py`` subprocess per device count (not in ``--smoke``)."""

import worker
from suite import section


@section("shard")
def run(ctx, out):
    if ctx.smoke:
        out["shard"] = {"skipped": "not in --smoke"}
        return
    rows = []
    print("\n== shard_map over forced host devices (same batch)")
    for d in ctx.shard_devices:
        r = worker.call("shard", d, ctx.shard_batch, worker.SCALING_GRID,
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
