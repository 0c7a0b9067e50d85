"""Time-series diagnosis on generated rig data with hidden effects (σ_x = 1 µm, σ_P = 20 kPa).

Seeds are noise realisations of one excitation (``generate_seeds``: the rig is
simulated once per case and every diagnosis reuses one compiled program).
Strengths are the nominal ones of ``benchmarks/detection_power.py`` (stated per
case below); that script runs 10 seeds × strengths × the whole library. The
excitations: the multisine (0.8 s at 250 Hz) for the motion effects, the
``resonance`` multisine (0.5 s at 800 Hz) for spool lag and entrained air.

Minutes per diagnosis on two cores: run with ``pytest -m expensive``."""

import pytest

from hydrajax.workflows.diagnosis import Rig, diagnose_time_series
from hydrajax.workflows.diagnosis.generator import generate_seeds

pytestmark = pytest.mark.expensive

RIG = Rig(PS=1e7, PR=0.0, alpha=2e-5, L=1e-3, A1=5e-4, A2=5e-4, V10=7e-5, V20=7e-5,
          stroke=0.2, beta=1e9, m=20.0, b=2000.0)
SEEDS = (0, 1, 2)
MULTISINE = ("multisine", 0.8, 250.0)
RESONANCE = ("resonance", 0.5, 800.0)


def _diagnose(hidden, excitation, candidates, seeds=SEEDS):
    kind, duration, rate = excitation
    records = generate_seeds(RIG, kind, hidden, seeds, duration=duration, rate=rate)
    return [diagnose_time_series(d, RIG, effects=candidates) for d in records]


# (hidden effect, its strength, excitation, rival candidates)
CASES = [
    ("coulomb_friction", {"mu": 200.0}, MULTISINE, ["cylinder_leakage"]),      # 4 % of P_S A
    # 0.12 L/(min MPa); on the slow multisine it is an alternative of a spool lag (below)
    ("cylinder_leakage", {"R_ip": 2e-12}, RESONANCE, ["coulomb_friction", "spool_dynamics"]),
    ("valve_lap", {"lap": -3e-5}, MULTISINE, ["valve_leakage"]),                # 3 % of L overlap
    ("valve_leakage", {"x0": 2e-5, "k": 0.3}, MULTISINE, ["valve_lap"]),        # x_0 = 2 % of L
    ("spool_dynamics", {"tau": 5e-3}, RESONANCE, ["entrained_air"]),            # 32 Hz spool
    ("entrained_air", {"X_air": 2e-3}, RESONANCE, ["spool_dynamics"]),          # 0.71 beta at 5 MPa
]


@pytest.mark.parametrize("name, strength, excitation, rivals", CASES, ids=[c[0] for c in CASES])
def test_hidden_effect_is_named_in_every_seed(name, strength, excitation, rivals):
    for rep in _diagnose({name: strength}, excitation, [name] + rivals):
        assert rep["effect"] == name
        assert rep["effects"] == [name]
        assert rep["gap_after"] < 1.3  # 1 = noise floor
        for k, v in strength.items():
            est = rep["parameters"][f"{name}.{k}"]
            assert abs(est["value"] - v) < 5 * est["standard_error"] + 0.1 * abs(v)


def test_leak_and_spool_lag_are_alternatives_on_the_slow_multisine():
    # On a mass-damper load P_L ~ (b v + m a)/A, so a cross-port leak R_ip P_L takes
    # R_ip b/A^2 off the flow gain (absorbed by alpha) and acts as a spool lag
    # tau = R_ip m/A^2 (0.16 ms here) as long as compressibility plays no part: on the
    # slow multisine the two fit alike (seed 0: Delta BIC -85.57 against -85.69) and
    # the report must name one and list the other in "alternatives"
    R_ip = 2e-12
    tau_equiv = R_ip * RIG.m / RIG.A1 ** 2
    for rep in _diagnose({"cylinder_leakage": {"R_ip": R_ip}}, MULTISINE,
                         ["cylinder_leakage", "spool_dynamics"]):
        other = {"cylinder_leakage": "spool_dynamics", "spool_dynamics": "cylinder_leakage"}
        assert rep["effect"] in other
        assert other[rep["effect"]] in rep["alternatives"][rep["effect"]]
        if rep["effect"] == "spool_dynamics":
            assert rep["parameters"]["spool_dynamics.tau"]["value"] == pytest.approx(
                tau_equiv, rel=0.3)
        assert rep["gap_after"] < 1.3


@pytest.mark.parametrize("excitation", [MULTISINE, RESONANCE], ids=["multisine", "resonance"])
def test_clean_data_answers_none(excitation):
    cands = ["coulomb_friction", "cylinder_leakage", "spool_dynamics", "entrained_air"]
    for rep in _diagnose({}, excitation, cands):
        assert rep["effect"] == "none"
        assert rep["effects"] == []
        assert rep["gap_after"] < 1.3


def test_two_hidden_effects_are_both_found():
    hidden = {"coulomb_friction": {"mu": 200.0}, "cylinder_leakage": {"R_ip": 2e-12}}
    for rep in _diagnose(hidden, MULTISINE, ["coulomb_friction", "cylinder_leakage",
                                             "valve_lap"]):
        assert sorted(rep["effects"]) == ["coulomb_friction", "cylinder_leakage"]
        assert rep["gap_after"] < 1.3


def test_weak_effect_is_not_claimed():
    # a tenth of the nominal air content (X = 2e-4: beta_eff = 0.96 beta at 5 MPa)
    # under the resonance excitation: the honest answers are "none" or "cannot tell"
    # (then the significant candidates are listed in "suspects"), never a wrong name
    for rep in _diagnose({"entrained_air": {"X_air": 2e-4}}, RESONANCE,
                         ["entrained_air", "spool_dynamics"]):
        assert rep["effect"] in ("none", "cannot tell", "entrained_air")
        assert "spool_dynamics" not in rep["effects"]
        if rep["effect"] == "cannot tell":
            assert rep["suspects"] and rep["effects"] == []
