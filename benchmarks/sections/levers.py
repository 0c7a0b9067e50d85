"""Section ``levers``: speed-ups measured by the suite that are not in the library.

``ClosedFormIncompressible``: the incompressible Chapter 3 model with the load
pressure from closed forms instead of the library's safeguarded Newton/bisection
``while_loop`` (which, under vmap, iterates until the slowest lane converges,
at every stage of every step):

* only land 1 open (u_2 = 0): with s = √(ΔP − P_L), c = α/√2, K = A v + R ΔP,
  R s² + c u_1 s − K = 0, so s = 2K / (c u_1 + √((c u_1)² + 4 R K)) (stable form);
* only land 2 open (u_1 = 0): with r = √(ΔP + P_L), K' = R ΔP − A v,
  r = 2K' / (c u_2 + √((c u_2)² + 4 R K'));
* both open (|x_v| < ε, underlap only): NEWTON_STEPS Newton steps from the root
  of the linearisation at P_L = 0;

each clipped to [−ΔP, ΔP] (the library's saturation where no root exists). The
branches are computed together and selected with ``where`` (no data-dependent
loop). Checked against the library's root by ``max_rel_dev``.

The section runs the ch3 section's simplified batch again with the closed-form
load pressure and compares run time and e_∞ with the library's model.
"""

from time import perf_counter as now
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from hydrajax.components.saturation import saturation
from hydrajax.systems.base import AbstractSystem
from hydrajax.systems.incompressible import IncompressibleSystem

import ch3
import jaxruns as jr
from suite import section

NEWTON_STEPS = 6


class ClosedFormIncompressible(AbstractSystem):
    """``base`` with P_L from closed forms (benchmark lever; symmetric matched spool)."""

    base: IncompressibleSystem
    state_names: ClassVar[tuple[str, ...]] = ("x_p", "v_p")

    def load_pressure(self, t, y):
        b = self.base
        xv = b.controller.spool_position(t, y, b)
        v = y[1]
        dp = b.supply.pressure_difference
        r = b.cylinder.leakage_coefficient
        a = b.area
        c = b.valve.flow_coefficient / jnp.sqrt(2.0)
        u1 = saturation(xv, b.valve.lap_1, b.valve.spool_stroke)
        u2 = saturation(-xv, b.valve.lap_2, b.valve.spool_stroke)
        k1 = a * v + r * dp
        s = 2 * k1 / (c * u1 + jnp.sqrt((c * u1) ** 2 + 4 * r * jnp.maximum(k1, 0.0)))
        p1 = dp - jnp.maximum(s, 0.0) ** 2
        k2 = r * dp - a * v
        q = 2 * k2 / (c * u2 + jnp.sqrt((c * u2) ** 2 + 4 * r * jnp.maximum(k2, 0.0)))
        p2 = jnp.maximum(q, 0.0) ** 2 - dp

        def g(p):
            return (c * jnp.sqrt(jnp.maximum(dp - p, 0.0)) * u1
                    - c * jnp.sqrt(jnp.maximum(dp + p, 0.0)) * u2 - a * v - r * p)

        sq = jnp.sqrt(dp)
        p = (c * sq * (u1 - u2) - a * v) / (r + c * (u1 + u2) / (2 * sq))
        for _ in range(NEWTON_STEPS):
            p = jnp.clip(p, -0.999 * dp, 0.999 * dp)
            gp, dg = jax.value_and_grad(g)(p)
            p = p - gp / dg
        both = (u1 > 0) & (u2 > 0)
        p = jnp.where(both, p, jnp.where(u2 > 0, p2, p1))
        return jnp.clip(p, -dp, dp)

    def vector_field(self, t, y):
        b = self.base
        force = b.area * self.load_pressure(t, y) - b.cylinder.friction_force(y[1])
        return jnp.stack([y[1], b.load.acceleration(y[0], y[1], force)])

    def initial_state(self):
        return self.base.initial_state()

    def state_scale(self):
        return self.base.state_scale()

    def outputs(self, t, y):
        b = self.base
        p_l = self.load_pressure(t, y)
        return {"Q_L": b.area * y[1] + b.cylinder.leakage_coefficient * p_l, "P_L": p_l}

    def out_of_stroke(self, y):
        return self.base.out_of_stroke(y)

    def pressure_out_of_range(self, y, margin):
        return self.base.pressure_out_of_range(y, margin)


@eqx.filter_jit
def max_rel_dev(stacked_simple, ts, ys):
    """max |P_L(closed form) − P_L(library)| / ΔP over given (lane, t, y) points."""
    cf = ClosedFormIncompressible(stacked_simple)

    def lane(s, c, t, y):
        return jax.vmap(lambda ti, yi: jnp.abs(c.load_pressure(ti, yi) - s.load_pressure(ti, yi)))(t, y)

    d = eqx.filter_vmap(lane)(stacked_simple, cf, ts, ys)
    return jnp.max(d) / stacked_simple.supply.pressure_difference[0]


@section("levers", needs=("ch3",))
def run(ctx, out):
    g = ctx.nominal()
    grid = ctx.grid
    _, simple, ts = jr.stacked(g.sc, grid)
    cf = ClosedFormIncompressible(simple)
    st = jr.settings()
    t0 = now()
    compiled = jr.batch.lower(cf, ts, st, grid).compile()
    compile_s = now() - t0
    t0 = now()
    q, steps, status = jr.block(compiled(cf, ts, st, grid))
    run_s = now() - t0
    # e_inf with the closed-form simplified model against the library's
    e = ch3.e_inf(g.q_full, np.asarray(q), grid)
    res = {"closed_form_load_pressure": {
        "compile_s": compile_s, "run_s": run_s, "library_run_s": g.run_simple_s,
        "speedup_simplified_model": g.run_simple_s / run_s,
        "steps_mean": float(np.asarray(steps).mean()), "steps_max": int(np.asarray(steps).max()),
        "all_success": bool((np.asarray(status) == 0).all()),
        "e_inf_max_rel_dev_vs_library": float(np.max(np.abs(e / g.e_inf - 1))),
        "grid_warm_s_with_lever": g.run_full_s + run_s,
        "grid_warm_s_library": g.run_full_s + g.run_simple_s}}
    out["levers"] = res
    r = res["closed_form_load_pressure"]
    print(f"\n== lever: closed-form P_L for the simplified model: run {run_s:.1f} s vs library "
          f"{g.run_simple_s:.1f} s ({r['speedup_simplified_model']:.1f}×), e_inf max rel dev "
          f"{r['e_inf_max_rel_dev_vs_library']:.1e}; grid warm {r['grid_warm_s_with_lever']:.1f} s "
          f"vs {r['grid_warm_s_library']:.1f} s")
