"""Section ``sweep``: wall time of ``hydrajax run sweeps/default.toml`` in a fresh
process (not in ``--smoke``). Also the helper that runs such a command."""

import json
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter as now

from suite import section

#: The sweep configuration the sweep and ray sections run.
DEFAULT_SWEEP = Path(__file__).resolve().parents[2] / "sweeps" / "default.toml"


def hydrajax_run(config, *options, timeout=3000):
    """``hydrajax run CONFIG --out <temporary folder> OPTIONS`` in a fresh process:
    (the finished process, its wall time [s], its summary.json or {} if none)."""
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "hydrajax.faces.cli", "run", str(config), "--out", d + "/res",
               *options]
        t0 = now()
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        wall = now() - t0
        summ = Path(d + "/res/summary.json")
        return p, wall, json.loads(summ.read_text()) if summ.exists() else {}


@section("sweep")
def run(ctx, out):
    if ctx.smoke:
        out["sweep_cli"] = {"skipped": "not in --smoke"}
        return
    p, wall, s = hydrajax_run(DEFAULT_SWEEP)
    out["sweep_cli"] = {"command": "hydrajax run sweeps/default.toml", "rc": p.returncode,
                        "wall_s": wall, "summary_wall_time_s": s.get("wall_time_s"),
                        "n_scenarios": s.get("n_scenarios"),
                        "stderr_tail": p.stderr[-500:] if p.returncode else ""}
    print(f"\n== hydrajax run sweeps/default.toml: rc {p.returncode}, wall {wall:.1f} s, "
          f"engine {s.get('wall_time_s')}")
