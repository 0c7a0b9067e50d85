"""Section ``circuit``: the Chapter 3 full model as a circuit (``as_circuit``)
against the hand-written ValveCylinderSystem, on a subset of the ch3 grid: same
solver steps, warm batch run time per executed lane-RHS of each, and their
ratio (``circuit_rhs_ratio``; issue target <= 1.2)."""

from time import perf_counter as now

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import hydrajax as hj
from hydrajax.kernel import simulate_batch
from hydrajax.systems.circuit_plants import as_circuit

import ch3
import jaxruns as jr
from suite import section


@eqx.filter_jit
def _steps(stacked, ts, solver_settings):
    """(final states, Q_L over the saved grid, steps, status)."""
    r = simulate_batch(stacked, ts, solver_settings, batched_ts=True)
    if "Q_L" in r.outputs:
        q = r.outputs["Q_L"]
    else:  # the circuit: Q_L = (Q_1 + Q_2)/2 with Q_1 = Q_A, Q_2 = −Q_B (eq. 2.5 signs)
        q = (r.outputs["valve.Q_A"] - r.outputs["valve.Q_B"]) / 2
    return r.states[..., -1, :], q, r.num_steps, r.status


@section("circuit")
def run(ctx, out):
    sc = ch3.scenarios(ctx.n_freq, ctx.sets)
    idx = np.arange(0, len(sc["mass"]), max(1, ctx.subset_stride // 2))
    sub = ch3.subset(sc, idx)
    full, simple = ch3.systems(sub)
    circuits = [as_circuit(s) for s in full]
    ts = jnp.asarray(ch3.save_grid(sub["frequency"], ctx.grid))
    st = jr.settings()
    res = {}
    for name, systems in (("hand_written", full), ("circuit", circuits)):
        stacked = jr.as_arrays(hj.stack(systems))
        t0 = now()
        compiled = _steps.lower(stacked, ts, st).compile()
        compile_s = now() - t0
        jr.block(compiled(stacked, ts, st))
        times = []
        for _ in range(3):
            t0 = now()
            final, q, steps, status = jr.block(compiled(stacked, ts, st))
            times.append(now() - t0)
        steps = np.asarray(steps)
        executed = steps.max() * len(steps) * jr.RHS_PER_STEP
        res[name] = {"compile_s": compile_s, "run_s": min(times), "steps": steps.tolist(),
                     "ok": int(np.sum(np.asarray(status) == 0)),
                     "ns_per_executed_rhs": min(times) / executed * 1e9,
                     "final": np.asarray(final), "q": np.asarray(q)}
    q_simple = np.asarray(jr.batch(jr.as_arrays(hj.stack(simple)), ts, st, ctx.grid)[0])
    e = {name: ch3.e_inf(res[name]["q"][:, -ctx.grid.window_points:], q_simple, ctx.grid)
         for name in res}
    e_dev = float(np.max(np.abs(e["circuit"] / e["hand_written"] - 1)))
    s_hw, s_c = np.array(res["hand_written"]["steps"]), np.array(res["circuit"]["steps"])
    same_steps = bool(np.all(s_hw == s_c))
    steps_dev = float(np.max(np.abs(s_c / s_hw - 1)))
    perm = [circuits[0].state_index(n) for n in ("cylinder.x_p", "cylinder.v_p", "chamber_1",
                                                 "chamber_2")]
    dev = float(np.max(np.abs(res["circuit"]["final"][:, perm] - res["hand_written"]["final"])
                       / np.asarray(full[0].state_scale())))
    for r in res.values():
        del r["final"], r["steps"], r["q"]
    ratio = res["circuit"]["ns_per_executed_rhs"] / res["hand_written"]["ns_per_executed_rhs"]
    out["circuit"] = {**res, "scenarios": len(idx), "same_steps": same_steps,
                      "steps_max_rel_dev": steps_dev, "lanes_with_other_steps":
                      int(np.sum(s_hw != s_c)), "final_state_max_scaled_dev": dev,
                      "e_inf_max_rel_dev": e_dev}
    out["circuit_rhs_ratio"] = ratio
    out["circuit_compile_ratio"] = res["circuit"]["compile_s"] / res["hand_written"]["compile_s"]
    print(f"\n== circuit: Chapter 3 full model as a circuit, {len(idx)} scenarios")
    for name, r in res.items():
        print(f"  {name:13s} compile {r['compile_s']:.2f} s, run {r['run_s']:.3f} s, "
              f"{r['ns_per_executed_rhs']:.0f} ns per executed lane-RHS, ok {r['ok']}")
    print(f"  steps: {int(np.sum(s_hw != s_c))} of {len(idx)} lanes differ (at most "
          f"{steps_dev:.1e} relative); final states within {dev:.1e} (scaled); e_inf within "
          f"{e_dev:.1e} relative; circuit_rhs_ratio {ratio:.3f}")
