"""Stiffness of the Chapter 3 nominal system: solver steps, explicit vs implicit,
with and without the laminar-transition regularisation of the orifice law.

    python benchmarks/stiffness.py --out stiffness.json [--smoke]

For f/f_h over [0.05, 1] and both valve types it records the steps each solver
takes over the same simulated time (10 input periods, tolerances below) and,
for each laminar-transition pressure p_t, the change in e_∞ of Q_L between the
full and the simplified model, against p_t = 0 (the thesis model).
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

import hydrajax as hj
from hydrajax.io.json_files import write_json
from hydrajax.kernel import SolverSettings, simulate_batch

L, ALPHA, PS, PR = 10e-3, 10e-6, 1.6e7, 3.7e5
BETA, AREA, VT, RIP, MASS, STROKE = 6.1e8, 5.8e-4, 40e-6, 1.8e-11, 20.0, 50e-3
RTOL, ATOL = 1e-8, 1e-10
PERIODS, PER_PERIOD = 10, 200


def full(f, lap, pt):
    valve = hj.UnifiedProportionalValve.symmetric(ALPHA, L, lap, transition_pressure=pt)
    cyl = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, RIP)
    return hj.ValveCylinderSystem(valve, cyl, hj.MassSpringDamper(MASS), hj.Supply(PS, PR),
                                  hj.OpenLoop(hj.Sine(1.5 * L, f)))


def simplified(f, lap):
    valve = hj.PiecewiseLinearValve(ALPHA, L, lap, lap)
    cyl = hj.DoubleActingCylinder.symmetric(AREA, VT, STROKE, BETA, RIP)
    return hj.IncompressibleSystem(valve, cyl, hj.MassSpringDamper(MASS), hj.Supply(PS, PR),
                                   hj.OpenLoop(hj.Sine(1.5 * L, f)))


def e_inf(q_full, q_simple):
    last = slice(-2 * PER_PERIOD, None)
    d = np.abs(q_full[:, last] - q_simple[:, last]).max(axis=1)
    return d / np.abs(q_simple[:, last]).max(axis=1)


def run(systems, ts, solver):
    settings = SolverSettings(solver, RTOL, ATOL, 400_000)
    t = time.perf_counter()
    res = simulate_batch(hj.stack(systems), ts, settings, batched_ts=True)
    jax.block_until_ready(res.states)
    return res, time.perf_counter() - t


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="stiffness.json")
    parser.add_argument("--smoke", action="store_true", help="two frequencies, one p_t")
    args = parser.parse_args()

    f_h = float(hj.hydraulic_natural_frequency(AREA, BETA, MASS, VT)) / (2 * np.pi)
    ratios = [0.1, 0.5] if args.smoke else [0.05, 0.1, 0.2, 1 / 3, 0.5, 0.75, 1.0]
    pts = [0.0, 1e5] if args.smoke else [0.0, 1e4, 1e5, 3e5]
    cases = [(r, lap) for lap in (0.1 * L, -0.1 * L) for r in ratios]
    ts = jnp.stack([jnp.linspace(0, PERIODS / (r * f_h), PERIODS * PER_PERIOD + 1)
                    for r, _ in cases])
    simple, _ = run([simplified(r * f_h, lap) for r, lap in cases], ts, "tsit5")
    out = {"rtol": RTOL, "atol": ATOL, "periods": PERIODS, "f_h_hz": f_h, "cases": []}
    steps = {}
    for solver in ("tsit5", "kvaerno5"):
        for pt in pts if solver == "tsit5" else [0.0]:
            res, wall = run([full(r * f_h, lap, pt) for r, lap in cases], ts, solver)
            err = e_inf(np.asarray(res.outputs["Q_L"]), np.asarray(simple.outputs["Q_L"]))
            steps[(solver, pt)] = (np.asarray(res.num_steps), err, np.asarray(res.status), wall)
    base_err = steps[("tsit5", 0.0)][1]
    print(f"f_h = {f_h:.1f} Hz, rtol = {RTOL}, atol = {ATOL}, {PERIODS} periods")
    print(f"{'valve':>12} {'f/f_h':>6} {'solver':>9} {'p_t [Pa]':>9} {'steps':>8} "
          f"{'e_inf':>8} {'Δe_inf rel':>10} {'status':>6}")
    for (solver, pt), (n, err, status, wall) in steps.items():
        for i, (r, lap) in enumerate(cases):
            kind = "underlapped" if lap > 0 else "overlapped"
            rel = float(err[i] / base_err[i] - 1)
            print(f"{kind:>12} {r:6.3f} {solver:>9} {pt:9.0e} {int(n[i]):8d} {err[i]:8.4f} "
                  f"{rel:10.2e} {int(status[i]):6d}")
            out["cases"].append(dict(valve=kind, f_ratio=r, solver=solver,
                                     transition_pressure=pt, steps=int(n[i]),
                                     e_inf=float(err[i]), e_inf_rel_change=rel,
                                     status=int(status[i])))
        out.setdefault("batch_wall_s", {})[f"{solver}_pt{pt:g}"] = wall
    write_json(args.out, out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
