"""Section ``circuit``: the Chapter 3 full model built from the circuit layer
against the last hand-written ``ValveCylinderSystem`` (:data:`BASELINE_COMMIT`,
before its right-hand side became the circuit's), on a subset of the ch3 grid:
warm batch run time per executed lane-RHS of each, their ratio
(``circuit_rhs_ratio``; issue target <= 1.2), and whether they take the same
solver steps to the same states.

Each side runs in fresh processes of this file (``python circuit.py ARGS``),
alternating, the baseline with its package exported by ``git archive``: the
same scenarios, the same helpers from ``benchmarks/``, the same environment.

Run alone:  python benchmarks/run.py --only circuit
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter as now

import numpy as np

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "benchmarks"

#: The last commit whose ValveCylinderSystem wrote its own land flows and
#: chamber continuity.
BASELINE_COMMIT = "e4aa7da"
#: Fresh-process rounds per side, alternating (this machine's load moves a
#: single round's time by up to 1.5x).
ROUNDS = 2


def measure(n_freq, sets, stride, grid_args, out_path):
    """Compile and time the batch of the ``stride``-th scenarios with whatever
    ``hydrajax`` is importable; write final states, Q_L, steps and timings to
    ``out_path`` (.npz)."""
    import equinox as eqx
    import jax.numpy as jnp

    import hydrajax as hj
    from hydrajax.kernel import simulate_batch

    import ch3
    import jaxruns as jr

    @eqx.filter_jit
    def steps(stacked, ts, solver_settings):
        r = simulate_batch(stacked, ts, solver_settings, batched_ts=True)
        return r.states[..., -1, :], r.outputs["Q_L"], r.num_steps, r.status

    grid = ch3.Grid(*grid_args)
    sc = ch3.scenarios(n_freq, [tuple(s) for s in sets])
    sub = ch3.subset(sc, np.arange(0, len(sc["mass"]), stride))
    full, simple = ch3.systems(sub)
    ts = jnp.asarray(ch3.save_grid(sub["frequency"], grid))
    st = jr.settings()
    stacked = jr.as_arrays(hj.stack(full))
    t0 = now()
    compiled = steps.lower(stacked, ts, st).compile()
    compile_s = now() - t0
    jr.block(compiled(stacked, ts, st))
    times = []
    for _ in range(3):
        t0 = now()
        final, q, n, status = jr.block(compiled(stacked, ts, st))
        times.append(now() - t0)
    q_simple = np.asarray(jr.batch(jr.as_arrays(hj.stack(simple)), ts, st, grid)[0])
    np.savez(out_path, final=np.asarray(final), q=np.asarray(q), steps=np.asarray(n),
             status=np.asarray(status), q_simple=q_simple, compile_s=compile_s,
             run_s=min(times), scale=np.asarray(full[0].state_scale()))


def _side(package_root, args, out_path):
    """:func:`measure` in a fresh process on the package in ``package_root``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(package_root), str(BENCH)]))
    cmd = [sys.executable, str(Path(__file__).resolve()), json.dumps(args), str(out_path)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=package_root,
                       timeout=1800)
    if p.returncode:
        return f"rc {p.returncode}: {p.stderr.strip()[-1500:]}"
    return None


def _summary(d, ch3, jr, grid):
    steps = d["steps"]
    executed = steps.max() * len(steps) * jr.RHS_PER_STEP
    return {"compile_s": float(d["compile_s"]), "run_s": float(d["run_s"]),
            "ok": int(np.sum(d["status"] == 0)),
            "ns_per_executed_rhs": float(d["run_s"]) / executed * 1e9,
            "e_inf": ch3.e_inf(d["q"][:, -grid.window_points:], d["q_simple"], grid)}


def run(ctx, out):
    import ch3
    import jaxruns as jr

    g = ctx.grid
    args = [ctx.n_freq, [list(s) for s in ctx.sets], max(1, ctx.subset_stride // 2),
            [g.periods, g.per_period, g.metric_periods, g.save_window_only]]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        base = d / "baseline"
        base.mkdir()
        archive = subprocess.run(f"git archive {BASELINE_COMMIT} hydrajax | tar -x -C {base}",
                                 shell=True, cwd=REPO, capture_output=True, text=True)
        if archive.returncode:
            out["circuit"] = {"error": f"git archive {BASELINE_COMMIT}: {archive.stderr[-300:]}"}
            return
        res, data = {}, {}
        for rep in range(ROUNDS):  # alternating, each side's fastest round kept
            for name, root in (("hand_written", base), ("circuit", REPO)):
                problem = _side(root, args, d / f"{name}.npz")
                if problem:
                    out["circuit"] = {"error": f"{name}: {problem}"}
                    print(f"\n== circuit: {name} failed: {problem}")
                    return
                new = dict(np.load(d / f"{name}.npz"))
                if name not in data or new["run_s"] < data[name]["run_s"]:
                    data[name] = new
        for name in data:
            res[name] = _summary(data[name], ch3, jr, g)
    hw, c = data["hand_written"], data["circuit"]
    e_dev = float(np.max(np.abs(res["circuit"]["e_inf"] / res["hand_written"]["e_inf"] - 1)))
    s_hw, s_c = hw["steps"], c["steps"]
    steps_dev = float(np.max(np.abs(s_c / s_hw - 1)))
    dev = float(np.max(np.abs(c["final"] - hw["final"]) / hw["scale"]))
    for r in res.values():
        del r["e_inf"]
    ratio = res["circuit"]["ns_per_executed_rhs"] / res["hand_written"]["ns_per_executed_rhs"]
    out["circuit"] = {**res, "baseline_commit": BASELINE_COMMIT, "scenarios": len(s_hw),
                      "same_steps": bool(np.all(s_hw == s_c)), "steps_max_rel_dev": steps_dev,
                      "lanes_with_other_steps": int(np.sum(s_hw != s_c)),
                      "final_state_max_scaled_dev": dev, "e_inf_max_rel_dev": e_dev}
    out["circuit_rhs_ratio"] = ratio
    out["circuit_compile_ratio"] = res["circuit"]["compile_s"] / res["hand_written"]["compile_s"]
    print(f"\n== circuit: Chapter 3 full model from the circuit layer against the "
          f"hand-written one of {BASELINE_COMMIT}, {len(s_hw)} scenarios, fresh processes")
    for name, r in res.items():
        print(f"  {name:13s} compile {r['compile_s']:.2f} s, run {r['run_s']:.3f} s, "
              f"{r['ns_per_executed_rhs']:.0f} ns per executed lane-RHS, ok {r['ok']}")
    print(f"  steps: {int(np.sum(s_hw != s_c))} of {len(s_hw)} lanes differ (at most "
          f"{steps_dev:.1e} relative); final states within {dev:.1e} (scaled); e_inf within "
          f"{e_dev:.1e} relative; circuit_rhs_ratio {ratio:.3f}")


if __name__ == "__main__":
    a = json.loads(sys.argv[1])
    measure(*a, sys.argv[2])
else:
    from suite import section

    run = section("circuit")(run)
