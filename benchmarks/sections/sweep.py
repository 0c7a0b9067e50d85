"""Section ``sweep``: wall time of ``hydrajax run sweeps/default.toml`` in a fresh
process (not in ``--smoke``), whole command (import, plan, compile, run, figures):

* ``default_first_s``: an empty program cache (a temporary ``HYDRAJAX_CACHE_DIR``);
* ``default_repeat_s``: the same command into a new output folder, the cache warm;
* baselines in the same run: ``--no-cache`` (compiles every time, as before the
  cache) on the default devices and with ``--devices 1`` (one device, as before
  both cores were the default).

Also the helper that runs such a command."""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter as now

from suite import section

#: The sweep configuration the sweep and ray sections run.
DEFAULT_SWEEP = Path(__file__).resolve().parents[2] / "sweeps" / "default.toml"


def hydrajax_run(config, *options, timeout=3000, env=None):
    """``hydrajax run CONFIG --out <temporary folder> OPTIONS`` in a fresh process
    (``env``: extra environment variables): (the finished process, its wall time [s],
    its summary.json or {} if none)."""
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "hydrajax.faces.cli", "run", str(config), "--out", d + "/res",
               *options]
        t0 = now()
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                           env=dict(os.environ, **(env or {})))
        wall = now() - t0
        summ = Path(d + "/res/summary.json")
        return p, wall, json.loads(summ.read_text()) if summ.exists() else {}


@section("sweep")
def run(ctx, out):
    if ctx.smoke:
        out["sweep_cli"] = {"skipped": "not in --smoke"}
        return
    rows = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {"HYDRAJAX_CACHE_DIR": cache}
        for name, options in (("first", ()), ("repeat", ()), ("no_cache", ("--no-cache",)),
                              ("no_cache_one_device", ("--no-cache", "--devices", "1"))):
            p, wall, s = hydrajax_run(DEFAULT_SWEEP, *options, env=env)
            rows[name] = {"options": list(options), "rc": p.returncode, "wall_s": wall,
                          "summary_wall_time_s": s.get("wall_time_s"),
                          "program": s.get("program"), "devices": s.get("devices"),
                          "stderr_tail": p.stderr[-500:] if p.returncode else ""}
    out["sweep_cli"] = {"command": "hydrajax run sweeps/default.toml", "runs": rows,
                        "wall_s": rows["first"]["wall_s"]}
    out["default_first_s"] = rows["first"]["wall_s"]
    out["default_repeat_s"] = rows["repeat"]["wall_s"]
    out["default_no_cache_one_device_s"] = rows["no_cache_one_device"]["wall_s"]
    print("\n== hydrajax run sweeps/default.toml (fresh process each, whole command)")
    for name, r in rows.items():
        engine = r["summary_wall_time_s"] or {}
        print(f"  {name:<20} rc {r['rc']}  wall {r['wall_s']:5.1f} s  compile "
              f"{engine.get('compile', float('nan')):5.1f} s  run {engine.get('run', float('nan')):4.1f} s"
              f"  devices {r['devices']}  program: {(r['program'] or {}).get('source')}")
