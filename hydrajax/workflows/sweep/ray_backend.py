"""Run a sweep's chunks as Ray tasks (optional extra: ``pip install hydrajax[ray]``).

Each chunk is one task; each task runs in an ordinary single-host JAX process
(a Ray worker), compiles the chunk function once per worker process, computes
its chunk and writes it to the chunked work store — the store in the output
folder is the meeting point, so the folder must be on a file system that every
node sees. A task whose worker dies is retried by Ray (``max_retries``); a
retried chunk recomputes the same inputs with the same compiled code and
rewrites the same Zarr chunk, so the final results do not depend on failures.
Chunks already finished (by any earlier run, local or on Ray) are skipped.

Multi-machine use::

    ray start --head                       # on the head node
    ray start --address=HEAD:6379          # on every other node
    hydrajax run sweeps/NAME.toml --ray auto --out /shared/results/NAME
"""

from __future__ import annotations

import dataclasses
import functools
import os
import signal
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .engine import (
    CompiledSweep,
    SweepOutcome,
    SweepPlan,
    assemble,
    chunk_inputs,
    compile_plan,
    finish,
    make_summary,
    plan_sweep,
    versions,
)
from .scenario import make_scenario_function, varying_paths
from .store import WorkStore, output_lock

@dataclasses.dataclass(frozen=True)
class _SpecKey:
    """A spec keyed by its digest (equal digests: the same sweep), hashable for the cache."""

    digest: str
    spec: object = dataclasses.field(compare=False, hash=False)


@functools.lru_cache(maxsize=4)
def _compiled(key: _SpecKey, chunk_size: int) -> CompiledSweep:
    """The compiled chunk function of a sweep, built once per worker process."""
    return compile_plan(plan_sweep(key.spec, chunk_size=chunk_size, devices=1))


def _run_chunk(spec, chunk_size: int, out_dir: str, meta: dict, k: int, kill_once: str | None):
    """Task body: compute chunk ``k`` of the plan and store it. Returns
    ``(k, compile_seconds, run_seconds, pid)``."""
    if kill_once is not None and k == 0:
        try:
            os.remove(kill_once)
        except FileNotFoundError:
            pass
        else:  # fault injection: this worker dies mid-task, as a lost node would
            os.kill(os.getpid(), signal.SIGKILL)
    plan = plan_sweep(spec, chunk_size=chunk_size, devices=1)
    misses = _compiled.cache_info().misses
    compiled = _compiled(_SpecKey(meta["digest"], spec), chunk_size)
    compile_seconds = compiled.compile_seconds if _compiled.cache_info().misses > misses else 0.0
    start = time.perf_counter()
    out = jax.block_until_ready(compiled.call(chunk_inputs(plan, k)))
    WorkStore(Path(out_dir), meta).write_chunk(k, {n: np.asarray(v) for n, v in out.items()})
    return k, compile_seconds, time.perf_counter() - start, os.getpid()


def _out_info(plan: SweepPlan) -> dict:
    fn = jax.vmap(make_scenario_function(plan.spec))
    example = {p: jax.ShapeDtypeStruct((plan.chunk_size,), jnp.float64) for p in varying_paths(plan.spec)}
    return dict(jax.eval_shape(fn, example))


def run_sweep_ray(plan: SweepPlan, out_dir: str | Path, *, max_retries: int = 3,
                  on_chunk=None, kill_once: str | Path | None = None) -> SweepOutcome:
    """Run ``plan`` with one Ray task per unfinished chunk (Ray must be initialised,
    ``ray.init(...)``). Same store layout and results as :func:`run_sweep`.

    ``kill_once``: fault injection — if this file exists, the worker that first
    runs chunk 0 deletes it and kills itself with SIGKILL (Ray then retries).
    ``out_dir`` is locked while it runs, as by :func:`run_sweep`."""
    with output_lock(out_dir):
        return _run_sweep_ray(plan, Path(out_dir), max_retries, on_chunk, kill_once)


def _run_sweep_ray(plan, out_dir, max_retries, on_chunk, kill_once) -> SweepOutcome:
    import ray

    t_start = time.perf_counter()
    digest = plan.spec.digest(versions())
    meta = {"digest": digest, "chunk_size": plan.chunk_size, "n_chunks": plan.n_chunks,
            "n_scenarios": plan.n_scenarios, "order": plan.order.tolist()}
    if WorkStore.finished(out_dir, meta):
        store, resumed = WorkStore(out_dir, meta), True
    else:
        store, resumed = WorkStore.open(out_dir, meta, _out_info(plan))
    done = store.done()
    task = ray.remote(max_retries=max_retries, retry_exceptions=False)(_run_chunk)
    spec_ref = ray.put(plan.spec)
    pending = [task.remote(spec_ref, plan.chunk_size, str(out_dir), meta, k,
                           None if kill_once is None else str(kill_once))
               for k in range(plan.n_chunks) if k not in done]
    run_start = time.perf_counter()
    compile_seconds, finished = 0.0, len(done)
    n = plan.n_scenarios
    if on_chunk:
        on_chunk(0, n, False)
    computed = len(pending)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        _, cs, _, _ = ray.get(ready[0])
        compile_seconds += cs
        finished += 1
        if on_chunk:
            on_chunk(min(finished * plan.chunk_size, n), n, False)
    run_seconds = time.perf_counter() - run_start
    dataset = assemble(plan, store.read_all(), digest)
    summary = make_summary(plan, dataset, digest, CompiledSweep(None, None, compile_seconds, 0,
                                                                 "compiled on the workers"),
                           run_seconds, time.perf_counter() - t_start, computed, resumed,
                           sum(min(plan.chunk_size, n - k * plan.chunk_size)
                               for k in range(plan.n_chunks) if k not in done))
    summary["backend"] = "ray"
    return finish(plan, dataset, summary, out_dir)
