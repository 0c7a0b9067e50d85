"""hydrajax side of the benchmarks: compiled batch and single-scenario runners."""

import equinox as eqx
import jax
import jax.numpy as jnp

import hydrajax as hj
from hydrajax.kernel import SolverSettings, simulate, simulate_batch

import ch3


def settings(solver="tsit5", rtol=ch3.RTOL, atol=ch3.ATOL):
    return SolverSettings(solver, rtol, atol, ch3.MAX_STEPS)


def _last(q):
    return q[..., -(ch3.METRIC_PERIODS * ch3.PER_PERIOD + 1):]


@eqx.filter_jit
def batch(stacked, ts, solver_settings):
    """Vmapped solve of stacked systems: (Q_L over the metric window, steps, status)."""
    r = simulate_batch(stacked, ts, solver_settings, batched_ts=True)
    return _last(r.outputs["Q_L"]), r.num_steps, r.status


@eqx.filter_jit
def single(system, ts, solver_settings):
    """One scenario (the same kernel call, no vmap)."""
    r = simulate(system, ts, solver_settings)
    return _last(r.outputs["Q_L"]), r.num_steps, r.status


@eqx.filter_jit
def pair_metrics(full_stack, simple_stack, ts, solver_settings):
    """Both models and e_∞ inside one compiled call: only metrics leave it."""
    qf, nf, sf = batch(full_stack, ts, solver_settings)
    qs, ns, ss = batch(simple_stack, ts, solver_settings)
    e = jnp.max(jnp.abs(qf - qs), axis=-1) / jnp.max(jnp.abs(qs), axis=-1)
    return e, nf, ns, sf, ss


def stacked(sc):
    full, simple = ch3.systems(sc)
    return hj.stack(full), hj.stack(simple), jnp.asarray(ch3.save_grid(sc["frequency"]))


def block(x):
    return jax.block_until_ready(x)
