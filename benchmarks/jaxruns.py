"""hydrajax side of the benchmarks: compiled batch and single-scenario runners.

Each runner takes the :class:`ch3.Grid` of its save times (a static argument: one
compilation per grid) and returns Q_L over that grid's metric window.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec

import hydrajax as hj
from hydrajax.kernel import SolverSettings, simulate, simulate_batch

import ch3

#: Tsit5 is FSAL: six new right-hand-side evaluations per step (accepted or not).
RHS_PER_STEP = 6


def settings(solver="tsit5", rtol=ch3.RTOL, atol=ch3.ATOL):
    return SolverSettings(solver, rtol, atol, ch3.MAX_STEPS)


@eqx.filter_jit
def batch(stacked, ts, solver_settings, grid):
    """Vmapped solve of stacked systems: (Q_L over the metric window, steps, status)."""
    r = simulate_batch(stacked, ts, solver_settings, batched_ts=True)
    return r.outputs["Q_L"][..., -grid.window_points:], r.num_steps, r.status


def sharded_batch(stacked, ts, solver_settings, grid, devices):
    """:func:`batch` with the scenario axis split over ``devices`` by ``shard_map``, as
    the sweep engine runs a chunk: a jitted function of (stacked arrays, ts)."""
    arrays, static = eqx.partition(stacked, eqx.is_array)
    scenario = PartitionSpec("scenario")

    def body(arrays, ts):
        r = simulate_batch(eqx.combine(arrays, static), ts, solver_settings, batched_ts=True)
        return r.outputs["Q_L"][..., -grid.window_points:], r.num_steps, r.status

    mesh = Mesh(np.asarray(devices), ("scenario",))
    return jax.jit(jax.shard_map(body, mesh=mesh, in_specs=(scenario, scenario),
                                 out_specs=scenario, check_vma=False)), arrays


@eqx.filter_jit
def single(system, ts, solver_settings, grid):
    """One scenario (the same kernel call, no vmap)."""
    r = simulate(system, ts, solver_settings)
    return r.outputs["Q_L"][..., -grid.window_points:], r.num_steps, r.status


def stacked(sc, grid):
    """(stacked full systems, stacked simplified systems, save times [s]) of the rows ``sc``."""
    full, simple = ch3.systems(sc)
    return hj.stack(full), hj.stack(simple), jnp.asarray(ch3.save_grid(sc["frequency"], grid))


def as_arrays(system):
    """``system`` with its Python-float leaves made arrays: Python floats are static
    to ``eqx.filter_jit`` (one compilation per value), arrays are traced (one
    compilation for every scenario of the same structure)."""
    return jax.tree.map(lambda x: jnp.asarray(x) if isinstance(x, float) else x, system)


def block(x):
    return jax.block_until_ready(x)
