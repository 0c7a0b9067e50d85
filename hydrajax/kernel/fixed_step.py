"""Fixed-step simulation for sampled records: classical Runge–Kutta, a set number of steps per sample.

For systems driven by a sampled input and fitted to the samples (hundreds of
save times, smooth right-hand side, no events), a fixed step compiles in a
fraction of the time of the adaptive solve of :func:`hydrajax.kernel.simulate`
and is differentiated in forward mode at the cost of one extra pass, which
makes least-squares fits with many candidate structures practical. The step
count is the caller's accuracy choice, stated explicitly (no default); the
global error is O(h⁴) with h the interval between save times over
``substeps``. Compare against :func:`hydrajax.kernel.simulate` at a tight
tolerance when choosing it.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from ..systems.base import AbstractSystem
from .simulate import SimulationResult
from .status import Status


def _rk4_states(system: AbstractSystem, ts, substeps):
    """States at ``ts`` from RK4 at ``substeps`` equal steps per interval (an int, or a
    traced integer for a forward-only solve)."""
    def f(t, y):
        return system.vector_field(t, y)

    def interval(y, span):
        t_a, t_b = span
        h = (t_b - t_a) / substeps

        def step(k, y):
            t = t_a + k * h
            k1 = f(t, y)
            k2 = f(t + h / 2, y + h / 2 * k1)
            k3 = f(t + h / 2, y + h / 2 * k2)
            k4 = f(t + h, y + h * k3)
            return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

        y = jax.lax.fori_loop(0, substeps, step, y)
        return y, y

    y0 = system.initial_state()
    _, ys = jax.lax.scan(interval, y0, (ts[:-1], ts[1:]))
    return jnp.concatenate([y0[None, :], ys], axis=0)


@eqx.filter_jit
def simulate_fixed_step(system: AbstractSystem, ts, substeps: int) -> SimulationResult:
    """Integrate ``system`` from ``ts[0]`` with RK4, ``substeps`` equal steps per interval.

    Never raises: ``status`` is :attr:`Status.NON_FINITE` when a state becomes
    NaN or infinite, :attr:`Status.OUT_OF_STROKE` / ``PRESSURE_OUT_OF_RANGE``
    when a saved state is outside the system's range (the solve does not stop
    early), else :attr:`Status.SUCCESS`.

    Args:
        system: an assembled system (its ``initial_state`` is the state at ``ts[0]``).
        ts: save times [s], strictly increasing, shape (n,).
        substeps: RK4 steps per interval between save times (static, >= 1).
    """
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"simulate_fixed_step(substeps={substeps!r}): must be an integer >= 1")
    ts = jnp.asarray(ts, float)
    system = system.prepared()
    ys = _rk4_states(system, ts, substeps)
    outputs = jax.vmap(system.outputs)(ts, ys)
    status = jnp.asarray(Status.SUCCESS, jnp.int32)
    pressure = jnp.any(jax.vmap(lambda y: system.pressure_out_of_range(y, 0.0))(ys))
    stroke = jnp.any(jax.vmap(system.out_of_stroke)(ys))
    status = jnp.where(pressure, Status.PRESSURE_OUT_OF_RANGE, status)
    status = jnp.where(stroke, Status.OUT_OF_STROKE, status)
    status = jnp.where(~jnp.all(jnp.isfinite(ys)), Status.NON_FINITE, status)
    steps = jnp.asarray(substeps * (ts.shape[0] - 1))
    return SimulationResult(ts=ts, states=ys, outputs=outputs, status=status, num_steps=steps,
                            num_accepted_steps=steps, t_final=ts[-1], final_state=ys[-1])


@eqx.filter_jit
def fixed_step_states(system: AbstractSystem, ts, substeps):
    """The states of :func:`simulate_fixed_step` alone, with ``substeps`` a traced
    integer (an array, >= 1): one compiled program serves every step count, e.g.
    to measure how the prediction changes with it. Forward evaluation only (no
    reverse-mode derivative through the loop's variable trip count)."""
    return _rk4_states(system.prepared(), jnp.asarray(ts, float),
                       jnp.asarray(substeps, jnp.int32))
