"""hydrajax benchmark suite (CPU).

    python benchmarks/run.py --out results.json [--smoke] [--only NAME ...]

Sections (``--only`` picks some): ch3 (Chapter 3 nominal grid against scipy and
the one-at-a-time loop), kernel (ns per right-hand-side evaluation against a
numba Tsit5 floor), lockstep (vmap lockstep waste, unsorted and bucketed),
levers (closed-form load pressure for the simplified model), saves (per-step
cost against saved points), scaling (10 → 1e5 scenarios, throughput and peak
RSS, one subprocess per size), shard (1, 2, 4 forced host devices with
shard_map), sweep (``hydrajax run sweeps/default.toml`` wall time), ray (the
same run on a local Ray cluster against the plain run), fit (leakage
multi-start fit, 256 starts, against a loop of single fits), actuator (``hydrajax
fit sweeps/fit_actuator.toml`` wall time against the same command on a baseline
commit), ch5 (Chapter 5 β sweep against scipy), diagnose (``hydrajax diagnose`` on
4000- and 40 000-row records, multiple against single shooting). kernel, lockstep and
levers reuse the ch3 run, which
then runs too. Each section is a module of ``sections/``.

Every speedup is a ratio of timings taken in the same run; the raw timings
sit beside it in the JSON, with the load average while the suite ran.
"""

import argparse
import os
import platform
import traceback
from pathlib import Path
from time import perf_counter as now

import jax

from hydrajax.io.json_files import dumps
from hydrajax.kernel.devices import use_host_cores

import sections  # noqa: F401  (registers the sections)
import suite


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results.json")
    ap.add_argument("--smoke", action="store_true", help="tiny grid, seconds (CI)")
    ap.add_argument("--only", nargs="*", choices=suite.ORDER, help="run only these sections")
    args = ap.parse_args()
    # the engine's default devices (one per core on CPU), as the commands set them; the
    # sections that time one device use the first one
    use_host_cores()
    ctx = suite.Ctx.build(args.smoke)
    out = {"smoke": args.smoke, "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                                            "jax": jax.__version__,
                                            "devices": len(jax.devices()),
                                            "loadavg_start": os.getloadavg()}}
    path = Path(args.out)
    t0 = now()
    for sec in suite.selected(args.only):
        try:
            sec.run(ctx, out)
        except Exception as err:  # keep the other sections' results
            traceback.print_exc()
            out.setdefault("errors", {})[sec.name] = f"{type(err).__name__}: {err}"
        path.write_text(dumps(out) + "\n")
    out["machine"]["loadavg_end"] = os.getloadavg()
    out["suite_wall_s"] = now() - t0
    path.write_text(dumps(out) + "\n")
    print(f"\nwrote {args.out} ({out['suite_wall_s']:.0f} s, load {out['machine']['loadavg_end']})")


if __name__ == "__main__":
    main()
