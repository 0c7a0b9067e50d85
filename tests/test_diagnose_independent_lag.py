"""A 5 ms spool lag on the independent simulator's resonance record (0.5 s at
800 Hz), which the local score test ranks low: found because, when the refits
of the candidates ranked first leave the gap above the noise floor, the rest are
refitted too (``SearchOptions.refit_rest``). Default suite: the two candidates
the score test ranks above the lag, and the lag; ``-m expensive``: every
candidate (the lag is then fifth of six). Records and helpers:
``test_diagnose_independent``."""

import pytest

import independent_rig as ir

from test_diagnose_independent import ALL, RESONANCE, SEEDS, diagnose_independent, named

#: Candidates of the spool-lag record: the two the score test ranks first with every
#: candidate offered (cylinder_leakage 360, valve_leakage 18.7 against the lag's 5.2,
#: fifth of six) and the lag; every candidate under -m expensive.
LAG_CANDIDATES = ["cylinder_leakage", "valve_leakage", "spool_dynamics"]


@pytest.mark.parametrize("candidates", [LAG_CANDIDATES,
                                        pytest.param(ALL, marks=pytest.mark.expensive)],
                         ids=["top_two_and_the_lag", "all"])
def test_strong_spool_lag_scored_low_is_still_found(tmp_path, candidates):
    (rep,) = diagnose_independent(tmp_path, {"spool_dynamics": ir.NOMINAL["spool_dynamics"]},
                                  RESONANCE, candidates, SEEDS[:1])
    first = {r["effect"]: r for r in rep["ranking"][0]}
    # the local score test does not rank it among the two refitted first ...
    ahead = sorted(first.values(), key=lambda r: -r["score_scaled"])[:2]
    assert "spool_dynamics" not in [r["effect"] for r in ahead]
    # ... the rest were refitted because those left the gap above the floor
    assert all(r["gap_heldout"] > rep["noise_floor_gap"] for r in ahead)
    assert first["spool_dynamics"]["refitted"]
    assert named(rep, "spool_dynamics")
    est = rep["parameters"]["spool_dynamics.tau"]
    assert abs(est["value"] - 5e-3) < 5 * est["standard_error"] + 5e-4
