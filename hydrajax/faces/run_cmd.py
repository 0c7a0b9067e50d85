"""``hydrajax run CONFIG``: run a sweep configuration (TOML) end to end.

Writes ``DIR/results.zarr`` (the labelled dataset), ``DIR/summary.json`` and
``DIR/figures/*.png|pdf``; ``DIR`` defaults to ``results/<config stem>``.
Re-running the same configuration into the same folder resumes: finished
chunks are kept. Exit codes: 0 done (even if some scenarios failed — see the
statuses), 2 invalid configuration, 1 engine error, 130 interrupted (resumable).
"""

from __future__ import annotations

import sys
import time
import traceback
from pathlib import Path

from tqdm import tqdm

from ..units import unit_suffix
from ..workflows.sweep import OutputFolderBusy, SweepSpecError, plan_sweep, run_sweep
from ..workflows.sweep.models import REQUIRED, get_model
from ..workflows.sweep.ray_backend import run_sweep_ray
from .config import ConfigError, load_config
from .figures.sweep import make_figures


#: How the ``wall time`` line names where the chunk program came from.
PROGRAM_SOURCES = {"cache": "program from the cache", "compiled": "compiled, now cached",
                   "cache (recompiled)": "traced program from the cache, compiled again"}


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run a sweep configuration (TOML)",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("config", type=Path, help="sweep configuration file (e.g. sweeps/default.toml)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: results/<config stem>[-<models>][-smoke])")
    p.add_argument("--dry-run", action="store_true",
                   help="validate and print the expanded grid (axes, scenarios, memory); run nothing")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="scenarios per compiled call (default: from available memory)")
    p.add_argument("--smoke", action="store_true",
                   help="quick check: every axis cut to its first and last entries, [smoke] overrides")
    p.add_argument("--devices", type=int, default=None,
                   help="local devices to shard scenarios over (default: all; on a CPU-only "
                        "machine one per core)")
    p.add_argument("--ray", metavar="ADDRESS", default=None,
                   help="run chunks as Ray tasks on the cluster at ADDRESS ('auto' for a "
                        "cluster started with `ray start`, 'local' for a new local one); "
                        "needs the ray extra: pip install hydrajax[ray]")
    p.add_argument("--retries", type=int, default=3,
                   help="with --ray: retries of a chunk whose worker died (default 3)")
    p.add_argument("--models", default=None, metavar="NAMES",
                   help="comma-separated [models] entries to run (default: all); metrics, "
                        "figures and headline entries of the others are left out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--list-parameters", action="store_true",
                   help="print the parameters the config's models read (path, SI unit, default) and exit")
    p.set_defaults(func=run)


class _Progress:
    """tqdm bar on a terminal, plain log lines otherwise."""

    def __init__(self, total: int):
        self.total = total
        self.start = time.perf_counter()
        self.bar = None
        if sys.stderr.isatty():
            self.bar = tqdm(total=total, unit="scenario", file=sys.stderr)
        self.last = 0

    def __call__(self, done: int, total: int, skipped: bool) -> None:
        if done == 0:  # compiled: the clock for the rate starts now
            self.start = time.perf_counter()
            return
        if self.bar is not None:
            self.bar.update(done - self.last)
        else:
            rate = done / max(time.perf_counter() - self.start, 1e-9)
            note = " (already done, skipped)" if skipped else ""
            print(f"[hydrajax run] {done}/{total} scenarios{note}, {rate:.2f} scenarios/s",
                  file=sys.stderr, flush=True)
        self.last = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def parameter_table(spec) -> str:
    """Parameter paths of the spec's models with SI unit, default and description."""
    rows, seen = [], set()
    for m in spec.models:
        for path, ps in get_model(m.builder).parameters.items():
            if path in seen:
                continue
            seen.add(path)
            default = ("required" if ps.default is REQUIRED else "optional" if ps.default is None
                       else str(ps.default).lower() if isinstance(ps.default, bool) else f"{ps.default:g}")
            rows.append((path, ps.unit, default, ps.description))
    width = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join(f"{r[0]:<{width[0]}}  {r[1]:<{width[1]}}  {r[2]:<{width[2]}}  {r[3]}" for r in rows)


def _run_on_ray(plan, out, args, progress):
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs the ray package: pip install hydrajax[ray]") from None
    ray.init(address=None if args.ray == "local" else args.ray, include_dashboard=False)
    try:
        return run_sweep_ray(plan, out, max_retries=args.retries, on_chunk=progress)
    finally:
        ray.shutdown()


def run(args) -> int:
    try:
        models = None if args.models is None else [m.strip() for m in args.models.split(",")]
        loaded = load_config(args.config, smoke=args.smoke, models=models)
        plan = plan_sweep(loaded.spec, chunk_size=args.chunk_size, devices=args.devices)
    except ConfigError as err:
        print(f"error: invalid configuration\n{err}", file=sys.stderr)
        return 2
    except SweepSpecError as err:
        print(f"error: invalid configuration\n{args.config}: {err}", file=sys.stderr)
        return 2
    if args.list_parameters:
        print(parameter_table(loaded.spec))
        return 0
    if args.dry_run:
        print(plan.describe())
        return 0
    stem = args.config.stem + ("" if models is None else "-" + "-".join(models))
    out = args.out or Path("results") / (stem + ("-smoke" if args.smoke else ""))
    print(plan.describe(), file=sys.stderr)
    print(f"[hydrajax run] preparing the program ({plan.chunk_size} scenarios per call) ...",
          file=sys.stderr, flush=True)
    progress = _Progress(plan.n_scenarios)
    try:
        if args.ray is not None:
            outcome = _run_on_ray(plan, out, args, progress)
        else:
            outcome = run_sweep(plan, out, on_chunk=progress)
    except OutputFolderBusy as err:
        progress.close()
        print(f"error: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        progress.close()
        print(f"\ninterrupted: finished chunks are kept in {out / 'work'}; run the same "
              "command again to resume", file=sys.stderr)
        return 130
    except Exception:  # an engine error: report it whole, exit 1
        progress.close()
        traceback.print_exc()
        return 1
    progress.close()
    figures = [] if args.no_figures else make_figures(outcome.dataset, loaded, out / "figures")
    s = outcome.summary
    wt = s["wall_time_s"]
    print(f"results: {out / 'results.zarr'}")
    print(f"summary: {out / 'summary.json'}")
    for f in figures:
        if f.suffix == ".png":
            print(f"figure:  {f} (+ .pdf)")
    print(f"scenarios: {s['n_scenarios']}, all models ok: {s['status']['all_models_ok']}; "
          + "; ".join(f"{m}: " + ", ".join(f"{k} {v}" for k, v in c.items())
                      for m, c in s["status"]["per_model"].items()))
    for m, reached in s["status"].get("limits", {}).items():
        print(f"limits reached ({m}, scenarios): "
              + ", ".join(f"{label} {n}" for label, n in reached.items()))
    rate = s["scenarios_per_s"]
    print(f"wall time: compile {wt['compile']:.1f} s ({PROGRAM_SOURCES.get(s['program']['source'], s['program']['source'])}), "
          f"run {wt['run']:.1f} s"
          + (f" ({rate:.2f} scenarios/s)" if rate else " (all chunks resumed)"))
    for name, h in s["headline"].items():
        if "max" in h:
            print(f"{name}: min {h['min']:.4g}{unit_suffix(h['units'])}, max {h['max']:.4g}"
                  f"{unit_suffix(h['units'])} at {h['argmax']}"
                  + (f"; periodicity <= {h['max_periodicity']:.1e}" if "max_periodicity" in h else ""))
    return 0
