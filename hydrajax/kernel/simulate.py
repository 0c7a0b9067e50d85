"""The one simulation entry point: a system over a time span with diffrax."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array

from ..systems.base import (
    DEFAULT_PRESSURE_MARGIN_FRACTION as DEFAULT_PRESSURE_MARGIN_FRACTION,
    AbstractSystem,
)
from .solver import SolverSettings
from .status import Status



class SimulationResult(eqx.Module):
    """What one (or a batch of) simulation(s) returns.

    Attributes:
        ts: save times [s], shape (..., n).
        states: states at ``ts`` in SI units, shape (..., n, n_states). After an
            early stop (see ``status``) the remaining rows are ``inf``.
        outputs: derived quantities at ``ts`` (dict of arrays (..., n)).
        status: :class:`Status` code per scenario (int).
        num_steps: solver steps taken (accepted + rejected) per scenario.
        num_accepted_steps: accepted steps per scenario.
        t_final: time the solve ended [s] (before ``ts[-1]`` after an early stop).
        final_state: state at ``t_final`` [SI].
    """

    ts: Array
    states: Array
    outputs: dict
    status: Array
    num_steps: Array
    num_accepted_steps: Array
    t_final: Array
    final_state: Array


def _status(sol, ys, final_rate) -> Array:
    result = sol.result
    status = jnp.asarray(Status.SUCCESS, jnp.int32)
    failed = result != diffrax.RESULTS.successful
    status = jnp.where(failed, Status.SOLVER_FAILURE, status)
    status = jnp.where(result == diffrax.RESULTS.max_steps_reached, Status.MAX_STEPS, status)
    stroke, pressure, nonfinite = sol.event_mask
    event = result == diffrax.RESULTS.event_occurred
    status = jnp.where(event & pressure, Status.PRESSURE_OUT_OF_RANGE, status)
    status = jnp.where(event & stroke, Status.OUT_OF_STROKE, status)
    status = jnp.where(event & nonfinite, Status.NON_FINITE, status)
    bad_values = ~jnp.all(jnp.isfinite(ys))
    status = jnp.where((status == Status.SUCCESS) & bad_values, Status.NON_FINITE, status)
    # A non-finite right-hand side makes the controller reject every step, so
    # the solve ends on max_steps or a step-size failure with finite states:
    # name the cause.
    stalled = (status == Status.MAX_STEPS) | (status == Status.SOLVER_FAILURE)
    return jnp.where(stalled & ~jnp.all(jnp.isfinite(final_rate)), Status.NON_FINITE, status)


def default_adjoint(settings: SolverSettings):
    """Reverse-mode adjoint that checkpoints every step.

    diffrax's default ``RecursiveCheckpointAdjoint()`` keeps O(log n) checkpoints
    and recomputes the steps in between on the backward pass. That is only
    correct if the recomputation takes the same accept/reject decisions as the
    forward pass. For this model family (kinks from spool saturation and land
    opening, tight tolerances) it does not, when the forward and backward passes
    are compiled as separate programs (``jax.grad`` of a jitted call): the
    gradient of the nominal Chapter 3 piston position w.r.t. α came out 26.2
    instead of 63.45 (finite differences and forward mode agree on 63.45).
    One checkpoint per step removes the recomputation; it costs memory only when
    differentiating (O(max_steps) states per scenario)."""
    return diffrax.RecursiveCheckpointAdjoint(checkpoints=settings.max_steps)


def _floats_as_arrays(tree):
    """Python-float leaves as 0-d float arrays (other leaves unchanged)."""
    return jax.tree.map(lambda x: jnp.asarray(x, float) if type(x) is float else x, tree)


def simulate(system: AbstractSystem, ts, settings: SolverSettings, *, t0=0.0,
             pressure_margin=None, adjoint=None) -> SimulationResult:
    """Integrate ``system`` from ``t0`` to ``ts[-1]`` and save at ``ts``.

    Never raises on a failed solve (``throw=False``): the outcome is
    ``result.status``. The solve stops early — and says why — when the piston
    leaves the stroke, a chamber pressure leaves [P_R − margin, P_S + margin]
    (``pressure_margin`` [Pa], default ``system.default_pressure_margin()``:
    0.1·(P_S − P_R), or 0.1 × a circuit's rated pressure), or a state becomes
    non-finite. States are integrated scaled by ``system.state_scale()``.

    Batches: ``jax.vmap(lambda s: simulate(s, ts, settings))(stack(systems))``,
    or :func:`simulate_batch`; each lane keeps its own step sizes and status.

    Args:
        system: an assembled system.
        ts: save times [s], increasing, ``ts[0] >= t0``.
        settings: solver and tolerances (:class:`SolverSettings`).
        t0: start time [s].
        pressure_margin: [Pa].
        adjoint: diffrax adjoint (e.g. ``diffrax.ForwardMode()`` for forward-mode
            Jacobians); default :func:`default_adjoint`.

    Compiled once per structure and shapes: parameters given as Python floats
    (in ``system``, ``settings``, ``t0``, ``pressure_margin``) are passed as
    arrays, so a loop over scenarios that differ only in parameter values reuses
    one compilation (a Python float would be a compile-time constant to
    ``eqx.filter_jit``, one compilation per value). The saved times do not
    change the solver's steps (saving interpolates inside steps): saving only a
    final window gives the same values there as saving the whole grid.
    """
    return _simulate(_floats_as_arrays(system), ts, _floats_as_arrays(settings),
                     t0=_floats_as_arrays(t0), pressure_margin=_floats_as_arrays(pressure_margin),
                     adjoint=adjoint)


@eqx.filter_jit
def _simulate(system, ts, settings, *, t0, pressure_margin, adjoint):
    system = system.prepared()
    ts = jnp.asarray(ts, float)
    scale = system.state_scale()
    if pressure_margin is None:
        pressure_margin = system.default_pressure_margin()

    def field(t, z, args):
        return system.vector_field(t, z * scale) / scale

    def out_of_stroke(t, z, args, **kwargs):
        return system.out_of_stroke(z * scale)

    def pressure(t, z, args, **kwargs):
        return system.pressure_out_of_range(z * scale, pressure_margin)

    def nonfinite(t, z, args, **kwargs):
        return ~jnp.all(jnp.isfinite(z))

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        settings.make_solver(),
        t0=t0,
        t1=ts[-1],
        dt0=settings.dt0,
        y0=system.initial_state() / scale,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=settings.make_controller(),
        event=diffrax.Event((out_of_stroke, pressure, nonfinite)),
        max_steps=settings.max_steps,
        adjoint=default_adjoint(settings) if adjoint is None else adjoint,
        throw=False,
    )
    ys = sol.ys[0] * scale[None, :]
    t_final, final_state = sol.ts[1][-1], sol.ys[1][-1] * scale
    final_rate = system.vector_field(t_final, final_state)
    outputs = jax.vmap(system.outputs)(ts, ys)
    return SimulationResult(
        ts=ts,
        states=ys,
        outputs=outputs,
        status=_status(sol, ys, final_rate),
        num_steps=sol.stats["num_steps"],
        num_accepted_steps=sol.stats["num_accepted_steps"],
        t_final=t_final,
        final_state=final_state,
    )


def simulate_batch(systems: AbstractSystem, ts, settings: SolverSettings, *,
                   batched_ts: bool = False, **kwargs) -> SimulationResult:
    """``simulate`` vmapped over a stacked batch of systems (see :func:`stack`).

    With ``batched_ts=True`` each scenario has its own save times (``ts`` of
    shape (batch, n))."""
    return eqx.filter_vmap(
        lambda s, t: simulate(s, t, settings, **kwargs),
        in_axes=(eqx.if_array(0), 0 if batched_ts else None),
    )(systems, ts)


def stack(items):
    """Stack identically structured pytrees (systems, components) along a new
    leading batch axis. Static fields must agree."""
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]), *items)
