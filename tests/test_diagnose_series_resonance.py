"""Time-series diagnosis on the ``resonance`` record (0.5 s at 800 Hz, two lines
near the hydraulic frequency): cross-port leakage, spool lag, entrained air.

Every effect named in seed 0 here (clean data: three seeds); ``-m expensive`` runs ten seeds
and asks for the issue's 9 of 10. See ``hidden_effects`` for the rig and noise."""

import pytest

from hidden_effects import RESONANCE, SEEDS, TEN_SEEDS, check_named, diagnose_seeds, share_named

# (hidden effect, its strength, rival candidates)
CASES = [
    # 0.12 L/(min MPa); on the slow multisine an alternative of a spool lag
    ("cylinder_leakage", {"R_ip": 2e-12}, ["coulomb_friction", "spool_dynamics"]),
    ("spool_dynamics", {"tau": 5e-3}, ["entrained_air"]),            # 32 Hz spool
    ("entrained_air", {"X_air": 2e-3}, ["spool_dynamics"]),          # 0.71 beta at 5 MPa
]
NONE_CANDIDATES = ["cylinder_leakage", "spool_dynamics", "entrained_air"]


#: Seed 0 of each case. Cross-port leakage and the spool lag (2–4 min each on two
#: cores) run under -m expensive: the default suite finds a spool lag on the
#: independent simulator's record (test_diagnose_independent_lag.py).
DEFAULT_CASES = [pytest.param(*c, id=c[0], marks=[pytest.mark.expensive] * (c[0] != "entrained_air"))
                 for c in CASES]


@pytest.mark.parametrize("name, strength, rivals", DEFAULT_CASES)
def test_hidden_effect_is_named(name, strength, rivals):
    # one seed here; ten under -m expensive (test_named_in_nine_of_ten_seeds)
    (rep,) = diagnose_seeds({name: strength}, RESONANCE, [name] + rivals, SEEDS[:1])
    check_named(rep, name, strength)


def test_clean_data_answers_none():
    for rep in diagnose_seeds({}, RESONANCE, NONE_CANDIDATES):
        assert rep["effect"] == "none"
        assert rep["effects"] == []
        assert rep["gap_after"] < 1.3


def test_weak_effect_is_not_claimed():
    # a tenth of the nominal air content (X = 2e-4: beta_eff = 0.96 beta at 5 MPa):
    # the honest answers are "none" or "cannot tell" (then the significant candidates
    # are listed in "suspects"), or the right name -- never a wrong one
    for rep in diagnose_seeds({"entrained_air": {"X_air": 2e-4}}, RESONANCE,
                              ["entrained_air", "spool_dynamics"]):
        assert rep["effect"] in ("none", "cannot tell", "entrained_air")
        assert "spool_dynamics" not in rep["effects"]
        if rep["effect"] == "cannot tell":
            assert rep["suspects"] and rep["effects"] == []


@pytest.mark.expensive
@pytest.mark.parametrize("name, strength, rivals", CASES, ids=[c[0] for c in CASES])
def test_named_in_nine_of_ten_seeds(name, strength, rivals):
    reports = diagnose_seeds({name: strength}, RESONANCE, [name] + rivals, TEN_SEEDS)
    assert share_named(reports, name) >= 0.9


@pytest.mark.expensive
def test_clean_data_answers_none_in_nine_of_ten_seeds():
    reports = diagnose_seeds({}, RESONANCE, NONE_CANDIDATES, TEN_SEEDS)
    assert share_named(reports, "none") >= 0.9
