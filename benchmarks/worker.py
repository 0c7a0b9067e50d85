"""Subprocess jobs of the benchmark suite (fresh process: own peak RSS, own XLA_FLAGS).

    python benchmarks/worker.py scaling N CHUNK [--periods P --per-period K --metric-periods M]
    python benchmarks/worker.py shard DEVICES BATCH [--periods P --per-period K --metric-periods M]

Prints one JSON line. The scaling job runs N scenarios of the full Chapter 3 model
in chunks of CHUNK (one compile), keeping only per-scenario metrics (max |Q_L| over
the metric window, steps, status): memory is bounded by the chunk, not by N. The
shard job runs BATCH scenarios split over DEVICES devices with ``shard_map``. Both
simulate the grid given by the options (``SCALING_GRID`` by default) and save only
its metric window. The suite starts them with :func:`call`.
"""

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

import hydrajax as hj
from hydrajax.io.json_files import dumps
from hydrajax.kernel import simulate

import ch3
import jaxruns as jr

#: The grid of a scaling scenario, and its f/f_h range: one input period (all of it
#: the metric window), so that 1e5 scenarios fit in minutes on 2 cores (the
#: per-scenario cost of the 10-period grid is in the ch3 section).
SCALING_GRID = ch3.Grid(periods=1, metric_periods=1)
SCALING_RATIOS = (0.2, 1.0)


def call(job, a, b, grid, env_extra=None, timeout=3000):
    """Run ``worker.py job a b`` on ``grid`` in a fresh process (environment plus
    ``env_extra``); its JSON result, or ``{"error": the end of its stderr}``."""
    env = dict(os.environ)
    env.update(env_extra or {})
    cmd = [sys.executable, str(Path(__file__).resolve()), job, str(a), str(b),
           "--periods", str(grid.periods), "--per-period", str(grid.per_period),
           "--metric-periods", str(grid.metric_periods)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    if p.returncode != 0:
        return {"error": p.stderr[-2000:]}
    return json.loads(p.stdout.strip().splitlines()[-1])


def scenario_rows(n):
    """n scenarios: Table 3.1 sets × valves cycled, f/f_h log-uniform, bucketed by ratio."""
    rng = np.random.default_rng(0)
    ratios = np.sort(np.exp(rng.uniform(*np.log(SCALING_RATIOS), n)))
    base = ch3.scenarios(1, ratio_range=(1.0, 1.0))
    k = np.arange(n) % len(base["mass"])
    sc = {key: v[k] for key, v in base.items()}
    sc["ratio"] = ratios
    sc["frequency"] = ratios * sc["omega_h"] / (2 * np.pi)
    return sc


def metric_fn(settings, grid):
    """Compiled (template, params) -> (max |Q_L| over the metric window, steps, status).

    The varying parameters are written into a stacked template inside the
    compiled function: building and checking one system object per scenario
    (~10 ms) would cost more than solving it."""
    window = grid.window_points
    # save only the metric window, in periods (the times at f = 1 Hz)
    u = ch3.time_grid(1.0, grid)[0, -window:]

    @eqx.filter_jit
    def run(template, p):
        two = lambda a: jnp.stack([a, a], axis=-1)  # noqa: E731
        stacked = eqx.tree_at(
            lambda m: (m.load.mass, m.cylinder.bulk_modulus, m.cylinder.areas,
                       m.cylinder.volumes, m.valve.supply_laps, m.valve.return_laps,
                       m.controller.signal.frequency),
            template,
            (p["mass"], p["beta"], two(p["area"]), two(p["vt"] / 2), two(p["lap"]),
             two(p["lap"]), p["frequency"]))
        ts = jnp.asarray(u)[None, :] / p["frequency"][:, None]

        def one(s, t):
            r = simulate(s, t, settings)
            q = r.outputs["Q_L"][-window:]
            return jnp.max(jnp.abs(q)), r.num_steps, r.status

        return eqx.filter_vmap(one)(stacked, ts)

    return run


PARAMS = ("mass", "beta", "area", "vt", "lap", "frequency")


def template(sc, n):
    """A stacked batch of n full systems (the structure the compiled call fills)."""
    full, _ = ch3.systems(ch3.subset(sc, np.zeros(1, int)))
    return hj.stack(full * n)


def params(sc, idx):
    return {k: jnp.asarray(sc[k][idx]) for k in PARAMS}


def peak_rss_gb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def scaling(n, chunk, grid):
    sc = scenario_rows(n)
    chunk = min(chunk, n)
    n_chunks = math.ceil(n / chunk)
    st = jr.settings()
    fn = metric_fn(st, grid)
    tpl = template(sc, chunk)
    t0 = time.perf_counter()
    compiled = fn.lower(tpl, params(sc, np.arange(chunk))).compile()
    compile_s = time.perf_counter() - t0
    steps, status, chunk_max = [], [], []
    t_build = 0.0
    t0 = time.perf_counter()
    for c in range(n_chunks):
        lo, hi = c * chunk, min((c + 1) * chunk, n)
        tb = time.perf_counter()
        idx = np.arange(lo, lo + chunk).clip(max=n - 1)  # pad the last chunk by repetition
        p = params(sc, idx)
        t_build += time.perf_counter() - tb
        _, ns, stt = jax.block_until_ready(compiled(tpl, p))
        ns, stt = np.asarray(ns)[:hi - lo], np.asarray(stt)[:hi - lo]
        steps.append(ns)
        status.append(stt)
        chunk_max.append(int(ns.max()))
    run_s = time.perf_counter() - t0
    steps = np.concatenate(steps)
    status = np.concatenate(status)
    executed = sum(m * chunk for m in chunk_max)
    return {"compile_s": compile_s, "run_s": run_s, "build_s": t_build, "chunk": chunk,
            "n_chunks": n_chunks, "scenarios_per_s": n / run_s,
            "rhs_per_s": float(steps.sum()) * jr.RHS_PER_STEP / run_s,
            "steps_mean": float(steps.mean()), "steps_max": int(steps.max()),
            "chunk_steps_max_mean": float(np.mean(chunk_max)),
            "lockstep_waste": executed / float(steps.sum()),
            "n_success": int((status == 0).sum()), "peak_rss_gb": peak_rss_gb(),
            "periods": grid.periods, "ratio_range": SCALING_RATIOS}


def shard(devices, batch, grid):
    assert len(jax.devices()) >= devices, jax.devices()
    sc = scenario_rows(batch)
    tpl = template(sc, batch)
    p = params(sc, np.arange(batch))
    st = jr.settings()
    fn = metric_fn(st, grid)
    mesh = Mesh(np.asarray(jax.devices()[:devices]), ("scn",))
    spec = PartitionSpec("scn")
    arrays, static = eqx.partition(tpl, eqx.is_array)
    t0 = time.perf_counter()
    compiled = jax.jit(lambda a, q: jax.shard_map(
        lambda a_, q_: fn(eqx.combine(a_, static), q_), mesh=mesh, in_specs=(spec, spec),
        out_specs=spec, check_vma=False)(a, q)).lower(arrays, p).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(arrays, p))
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(arrays, p))
        times.append(time.perf_counter() - t0)
    steps = np.asarray(out[1])
    return {"compile_s": compile_s, "run_s": min(times), "runs_s": times, "batch": batch,
            "steps_sum": int(steps.sum()), "n_devices_visible": len(jax.devices()),
            "peak_rss_gb": peak_rss_gb()}


JOBS = {"scaling": scaling, "shard": shard}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("job", choices=sorted(JOBS))
    ap.add_argument("a", type=int, help="scaling: scenarios; shard: devices")
    ap.add_argument("b", type=int, help="scaling: lanes per chunk; shard: scenarios")
    ap.add_argument("--periods", type=int, default=SCALING_GRID.periods)
    ap.add_argument("--per-period", type=int, default=SCALING_GRID.per_period)
    ap.add_argument("--metric-periods", type=int, default=SCALING_GRID.metric_periods)
    args = ap.parse_args()
    grid = ch3.Grid(periods=args.periods, per_period=args.per_period,
                    metric_periods=args.metric_periods)
    print(dumps(JOBS[args.job](args.a, args.b, grid), indent=None))


if __name__ == "__main__":
    main()
