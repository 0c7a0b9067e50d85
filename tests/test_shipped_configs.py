"""Every shipped sweep config validates, and the ones not covered by their own
tests run end to end in smoke mode with their study-specific analyses."""

import json
from pathlib import Path

import pytest

from hydrajax.faces.cli import main

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
RUN_CONFIGS = sorted(p for p in SWEEPS.glob("*.toml") if not p.stem.startswith("fit_"))


@pytest.mark.parametrize("config", RUN_CONFIGS, ids=lambda p: p.stem)
def test_shipped_config_validates(config, capsys):
    assert main(["run", str(config), "--dry-run"]) == 0
    assert "scenarios:" in capsys.readouterr().out


@pytest.mark.slow
def test_ch5_smoke_run_reports_the_marginal_bulk_modulus(tmp_path):
    out = tmp_path / "ch5"
    assert main(["run", str(SWEEPS / "ch5_bulk_modulus.toml"), "--smoke", "--out", str(out),
                 "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # smoke grid: β/β_nom = 0.05 (unstable) and 10 (stable); the bisection between
    # them must land on the Routh–Hurwitz boundary of the cancelled loop (5.14)
    analytic = summary["beta_marginal_ratio_analytic"]
    assert summary["beta_marginal_ratio"] == pytest.approx(analytic, rel=2e-3)
    lo, hi = summary["beta_marginal_bracket_ratio"]
    assert lo < summary["beta_marginal_ratio"] < hi and hi / lo - 1 < 1e-3
    # at β_nom the loop tracks the 50 mm sine to within the 1 mm bound
    assert 0 < summary["max_error_nominal"] < 1e-3
    assert 0 < summary["ss_error_nominal"] <= summary["max_error_nominal"]
    assert summary["robust_range_by_controller"]["singular_perturbation"] == [10.0, 10.0]
