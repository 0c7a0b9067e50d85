"""Section ``actuator``: wall time of ``hydrajax fit sweeps/fit_actuator.toml`` in a fresh
process, against the code of a baseline commit (not in ``--smoke``).

The baseline is the package of :data:`BASELINE_COMMIT` (the actuator fit before its
least-squares programs were shared across search rounds) with that commit's
``sweeps/fit_actuator.toml``, taken from the repository's history with ``git
archive`` into a temporary folder and run there with the same interpreter and
data; it is skipped (and said so) where git or that commit is missing. Today's
configuration has candidates the baseline does not know, so the comparison is
like for like: the baseline's configuration, run by the baseline and by today's
code (``speedup_vs_baseline``, only when both runs succeed). Every run writes
figures, as the command does by default. Today's configuration runs twice: with
an empty program cache (``actuator_fit_s``) and again with it warm
(``actuator_fit_repeat_s``).
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from time import perf_counter as now

from suite import section

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "sweeps" / "fit_actuator.toml"
#: The record the configuration names, as an absolute path (each run has its own folder).
DATA = REPO.parent / "shared" / "data" / "hydraulic_actuator" / "actuator_train.csv"

#: The commit whose actuator fit is the baseline (one least-squares program per round).
BASELINE_COMMIT = "04dfb8e"


def export_baseline(folder) -> str | None:
    """Write the ``hydrajax`` package of :data:`BASELINE_COMMIT` and its
    ``sweeps/fit_actuator.toml`` into ``folder`` (run the baseline with
    ``cwd=folder``); ``None``, or why it could not."""
    archive = subprocess.run(f"git archive {BASELINE_COMMIT} hydrajax sweeps/fit_actuator.toml "
                             f"| tar -x -C {folder}",
                             shell=True, cwd=REPO, capture_output=True, text=True)
    if archive.returncode:
        return f"git archive {BASELINE_COMMIT}: {archive.stderr.strip()[-300:]}"
    return None


def hydrajax_fit(package_root, cache, timeout=3000, config=CONFIG):
    """``hydrajax fit CONFIG --data DATA`` on the ``hydrajax`` package in
    ``package_root``, in a fresh process run from there (``python -m`` puts the current
    folder first on the path), with the program cache in ``cache``: (rc, wall time [s],
    summary.json or {}, stderr tail)."""
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, PYTHONPATH=str(package_root), HYDRAJAX_CACHE_DIR=str(cache))
        cmd = [sys.executable, "-m", "hydrajax.faces.cli", "fit", str(config), "--data",
               str(DATA), "--out", d + "/res"]
        t0 = now()
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                           cwd=package_root, env=env)
        wall = now() - t0
        summ = Path(d + "/res/summary.json")
        return (p.returncode, wall, json.loads(summ.read_text()) if summ.exists() else {},
                p.stderr[-500:])


def _digest(summary):
    """What the comparison of two fits looks at."""
    aug = summary.get("augmented", {})
    return {"effects": summary.get("effects"), "cost": aug.get("cost"),
            "num_steps": aug.get("num_steps"), "rms_test": summary.get("rms", {}).get("test"),
            "values": summary.get("augmented_values")}


@section("actuator")
def run(ctx, out):
    if ctx.smoke:
        out["actuator_fit"] = {"skipped": "not in --smoke"}
        return
    with tempfile.TemporaryDirectory() as cache:  # first run: an empty program cache
        rc, wall, summary, err = hydrajax_fit(REPO, cache)
        res = {"command": "hydrajax fit sweeps/fit_actuator.toml", "rc": rc, "wall_s": wall,
               **_digest(summary), "stderr_tail": err if rc else "", "load": os.getloadavg()}
        rrc, rwall, rsummary, rerr = hydrajax_fit(REPO, cache)  # again, the cache warm
        res["repeat"] = {"rc": rrc, "wall_s": rwall, **_digest(rsummary),
                         "stderr_tail": rerr if rrc else "", "load": os.getloadavg()}
    with tempfile.TemporaryDirectory() as d:
        problem = export_baseline(d)
        if problem:
            res["baseline"] = {"skipped": problem}
        else:
            # like for like: the baseline's own study (its configuration: fewer
            # candidates than today's), run by the baseline and by today's code
            old_config = Path(d) / "sweeps" / "fit_actuator.toml"
            brc, bwall, bsummary, berr = hydrajax_fit(d, Path(d) / "unused-cache",
                                                      config=old_config)
            res["baseline"] = {"commit": BASELINE_COMMIT, "rc": brc, "wall_s": bwall,
                               **_digest(bsummary), "stderr_tail": berr if brc else "",
                               "load": os.getloadavg()}
            with tempfile.TemporaryDirectory() as cache:
                nrc, nwall, nsummary, nerr = hydrajax_fit(REPO, cache, config=old_config)
            res["baseline_config_now"] = {"rc": nrc, "wall_s": nwall, **_digest(nsummary),
                                          "stderr_tail": nerr if nrc else "",
                                          "load": os.getloadavg()}
            if brc == 0 and nrc == 0:  # a failed run's wall time is not a timing
                res["speedup_vs_baseline"] = bwall / nwall
    out["actuator_fit"] = res
    out["actuator_fit_s"] = wall
    out["actuator_fit_repeat_s"] = rwall
    base = res["baseline"]
    print(f"\n== hydrajax fit sweeps/fit_actuator.toml: rc {rc}, wall {wall:.1f} s (repeat, "
          f"cache warm: {rwall:.1f} s), effects {res['effects']}; baseline {BASELINE_COMMIT}: "
          + (f"rc {base['rc']}, wall {base['wall_s']:.1f} s, effects {base['effects']}; "
             f"today's code on the baseline's configuration: rc "
             f"{res['baseline_config_now']['rc']}, wall "
             f"{res['baseline_config_now']['wall_s']:.1f} s, effects "
             f"{res['baseline_config_now']['effects']}" if "wall_s" in base
             else base["skipped"]))
