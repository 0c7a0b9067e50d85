"""Time-series diagnosis on generated rig data with a hidden effect (σ_x = 1 µm, σ_P = 20 kPa).

Kept small for the suite (0.8 s at 250 Hz, two candidates, one seed per case);
``benchmarks/detection_power.py`` runs every effect over 10 seeds and strengths."""

import pytest

from hydrajax.workflows.diagnosis import Rig, diagnose_time_series, generate

# A few minutes each on two cores: run with `pytest -m expensive`.
pytestmark = pytest.mark.expensive

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)
CANDIDATES = ["coulomb_friction", "cylinder_leakage"]


def _run(hidden, seed):
    data = generate(RIG, "multisine", hidden, seed=seed, duration=0.8, rate=250.0)
    return diagnose_time_series(data, RIG, effects=CANDIDATES, refit_top=1)


def test_hidden_coulomb_friction_is_named_and_gap_closes():
    # 200 N = 4 % of the stall force P_S·A = 5 kN
    rep = _run({"coulomb_friction": {"mu": 200.0}}, 0)
    assert rep["effect"] == "coulomb_friction"
    assert rep["effects"] == ["coulomb_friction"]
    assert rep["gap_before"] > 3.0
    assert rep["gap_after"] < 1.3  # 1 = noise floor
    mu = rep["parameters"]["coulomb_friction.mu"]
    assert abs(mu["value"] - 200.0) < max(5 * mu["standard_error"], 10.0)


def test_clean_data_answers_none():
    rep = _run({}, 1)
    assert rep["effect"] == "none"
    assert rep["effects"] == []
    assert rep["gap_after"] < 1.3
