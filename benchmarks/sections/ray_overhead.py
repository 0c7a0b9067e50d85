"""Section ``ray``: Ray-chunk overhead, ``hydrajax run`` on Ray (local cluster) against
the plain run; skipped unless ``hydrajax[ray]`` is installed.

The same configuration and chunk layout (``sweeps/default.toml``, chunks of
``CHUNK``), each run a fresh subprocess, alternating plain / Ray / plain / Ray.
Reported: wall time of the command, the engine's run and compile seconds
(on Ray, compile is summed over the worker processes, each of which compiles
the chunk function once), and the ratio of wall times.
"""

import importlib.util
import os

from sections.sweep import DEFAULT_SWEEP, hydrajax_run
from suite import section

CHUNK = 4
ROUNDS = 2


def _one(ray, smoke):
    options = ["--chunk-size", str(CHUNK)] + (["--smoke"] if smoke else []) \
        + (["--ray", "local"] if ray else [])
    p, wall, s = hydrajax_run(DEFAULT_SWEEP, *options)
    return {"rc": p.returncode, "wall_s": wall, "engine": s.get("wall_time_s"),
            "backend": s.get("backend"), "chunks": s.get("chunks"),
            "stderr_tail": p.stderr[-800:] if p.returncode else ""}


@section("ray")
def run(ctx, out):
    # ray is an optional extra, used only by the subprocesses: ask whether it is there
    if importlib.util.find_spec("ray") is None:
        out["ray"] = {"skipped": "ray not installed (pip install hydrajax[ray])"}
        return
    rows = []
    for _ in range(1 if ctx.smoke else ROUNDS):
        for ray_on in (False, True):
            r = _one(ray_on, ctx.smoke)
            r["ray"] = ray_on
            r["load"] = os.getloadavg()[0]
            rows.append(r)
            print(f"  {'ray  ' if ray_on else 'plain'}: rc {r['rc']}, wall {r['wall_s']:.1f} s, "
                  f"engine {r['engine']}, load {r['load']:.1f}")
    ok = [r for r in rows if r["rc"] == 0]
    plain = min((r["wall_s"] for r in ok if not r["ray"]), default=None)
    on_ray = min((r["wall_s"] for r in ok if r["ray"]), default=None)
    out["ray"] = {"config": "sweeps/default.toml", "chunk_size": CHUNK, "rows": rows,
                  "plain_wall_s_best": plain, "ray_wall_s_best": on_ray,
                  "ray_over_plain_wall": on_ray / plain if plain and on_ray else None}
    if plain and on_ray:
        print(f"\n== Ray-chunk overhead: best wall plain {plain:.1f} s, Ray local {on_ray:.1f} s "
              f"({on_ray / plain:.2f}x)")
