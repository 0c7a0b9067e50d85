"""The benchmark suite still runs and writes its JSON (tiny grid; not a timing test).

About 70 s of CPU: six XLA compilations (batched and single-scenario, full and
simplified models, the scaling worker), one numba compilation and the two of
the multi-start fit (vmapped and single)."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("numba")


@pytest.mark.slow
def test_benchmark_smoke(tmp_path):
    out = tmp_path / "results.json"
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--out", str(out),
         "--only", "ch3", "kernel", "lockstep", "scaling", "fit"],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("ch3_speedup_vs_scipy", "ch3_speedup_vs_loop", "ch3_wall_s",
                "rhs_ratio_vs_kernel", "lockstep_waste", "peak_rss_gb_1e5", "ch3_batch_vs_numba",
                "ch3_wall_one_device_s"):
        assert isinstance(res[key], float) and math.isfinite(res[key]) and res[key] > 0, key
    assert res["ch3"]["all_success"]
    # every baseline reached the batch's e_inf (matched accuracy)
    assert res["ch3"]["loop"]["e_inf_within_1pct"]
    for method in res["ch3"]["scipy"].values():
        assert method["e_inf_within_1pct"], method["e_inf_max_rel_dev_vs_batch"]
    assert res["kernel"]["numba_e_inf_max_rel_dev_vs_batch"] < 0.01
    assert "raw" not in res and res["ch3"]["timings"]["run_full_s"] > 0
    # the hydrajax runs save only the metric window (smoke: 1 period of 200 points)
    assert res["ch3"]["save_window_only"] and res["ch3"]["saved_points_per_lane"] == 201
    fit = res["fit"]
    assert fit["loop_converged_both"] >= 1 and fit["estimates_max_rel_dev_many_vs_loop"] < 1e-6
    assert math.isfinite(res["fit_multistart_speedup_vs_loop"])
