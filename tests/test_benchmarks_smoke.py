"""The benchmark suite still runs and writes its JSON (tiny grid; not a timing test).

About 50 s of CPU: six XLA compilations (batched and single-scenario, full and
simplified models, the scaling worker) and one numba compilation."""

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
         "--only", "ch3", "kernel", "lockstep", "scaling"],
        capture_output=True, text=True, cwd=ROOT, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("ch3_speedup_vs_scipy", "ch3_speedup_vs_loop", "ch3_wall_s",
                "rhs_ratio_vs_kernel", "lockstep_waste", "peak_rss_gb_1e5"):
        assert isinstance(res[key], float) and math.isfinite(res[key]) and res[key] > 0, key
    assert res["ch3"]["all_success"]
    # every baseline reached the batch's e_inf (matched accuracy)
    assert res["ch3"]["loop"]["e_inf_within_1pct"]
    for method in res["ch3"]["scipy"].values():
        assert method["e_inf_within_1pct"], method["e_inf_max_rel_dev_vs_batch"]
    assert res["kernel"]["numba_e_inf_max_rel_dev_vs_batch"] < 0.01
    assert "raw" not in res and res["ch3"]["timings"]["run_full_s"] > 0
