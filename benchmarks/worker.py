"""Subprocess jobs of the benchmark suite (fresh process: own peak RSS, own XLA_FLAGS).

    python benchmarks/worker.py scaling N CHUNK SMOKE
    python benchmarks/worker.py shard DEVICES BATCH SMOKE

Prints one JSON line. The scaling job runs N scenarios of the full Chapter 3 model
in chunks of CHUNK (one compile), keeping only per-scenario metrics (max |Q_L| over
the last period, steps, status): memory is bounded by the chunk, not by N.
"""

import json
import math
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import ch3  # noqa: E402

#: Simulated input periods per scaling scenario, and its f/f_h range: short
#: runs so that 1e5 scenarios fit in minutes on 2 cores (the per-scenario cost
#: of the 10-period grid is in the ch3 section).
SCALING_PERIODS = 1
SCALING_RATIOS = (0.2, 1.0)


def scenario_rows(n, smoke):
    """n scenarios: Table 3.1 sets × valves cycled, f/f_h log-uniform, bucketed by ratio."""
    rng = np.random.default_rng(0)
    ratios = np.sort(np.exp(rng.uniform(*np.log(SCALING_RATIOS), n)))
    base = ch3.scenarios(1, ratio_range=(1.0, 1.0))
    k = np.arange(n) % len(base["mass"])
    sc = {key: v[k] for key, v in base.items()}
    sc["ratio"] = ratios
    sc["frequency"] = ratios * sc["omega_h"] / (2 * np.pi)
    return sc


def metric_fn(settings):
    """Compiled (template, params) -> (max |Q_L| over the last period, steps, status).

    The varying parameters are written into a stacked template inside the
    compiled function: building and checking one system object per scenario
    (~10 ms) would cost more than solving it."""
    from hydrajax.kernel import simulate

    # save only the last period (the metric window; all of it for 1 period)
    u = np.linspace(0.0, ch3.PERIODS, ch3.PERIODS * ch3.PER_PERIOD + 1)[-(ch3.PER_PERIOD + 1):]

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
            q = r.outputs["Q_L"][-(ch3.PER_PERIOD + 1):]
            return jnp.max(jnp.abs(q)), r.num_steps, r.status

        return eqx.filter_vmap(one)(stacked, ts)

    return run


PARAMS = ("mass", "beta", "area", "vt", "lap", "frequency")


def template(sc, n):
    """A stacked batch of n full systems (the structure the compiled call fills)."""
    import hydrajax as hj

    full, _ = ch3.systems(ch3.subset(sc, np.zeros(1, int)))
    return hj.stack(full * n)


def params(sc, idx):
    return {k: jnp.asarray(sc[k][idx]) for k in PARAMS}


def peak_rss_gb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e9


def scaling(n, chunk, smoke):
    import jaxruns as jr

    ch3.PERIODS = SCALING_PERIODS
    sc = scenario_rows(n, smoke)
    chunk = min(chunk, n)
    n_chunks = math.ceil(n / chunk)
    st = jr.settings()
    fn = metric_fn(st)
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
            "rhs_per_s": float(steps.sum()) * 6 / run_s,
            "steps_mean": float(steps.mean()), "steps_max": int(steps.max()),
            "chunk_steps_max_mean": float(np.mean(chunk_max)),
            "lockstep_waste": executed / float(steps.sum()),
            "n_success": int((status == 0).sum()), "peak_rss_gb": peak_rss_gb(),
            "periods": SCALING_PERIODS, "ratio_range": SCALING_RATIOS}


def shard(devices, batch, smoke):
    from jax.sharding import Mesh, PartitionSpec

    import jaxruns as jr

    ch3.PERIODS = SCALING_PERIODS
    assert len(jax.devices()) >= devices, jax.devices()
    sc = scenario_rows(batch, smoke)
    tpl = template(sc, batch)
    p = params(sc, np.arange(batch))
    st = jr.settings()
    fn = metric_fn(st)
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


if __name__ == "__main__":
    job, a, b, smoke = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), bool(int(sys.argv[4]))
    res = scaling(a, b, smoke) if job == "scaling" else shard(a, b, smoke)
    print(json.dumps(res))
