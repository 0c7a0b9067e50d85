"""Time-series diagnosis on the multi-sine record (0.8 s at 250 Hz): the motion effects.

Every effect named in seed 0 here (clean data: three seeds; the alternatives and the
two-effect record in seed 0, three seeds under ``-m expensive``); ``-m expensive`` runs
ten seeds and asks for the issue's 9 of 10. See ``hidden_effects`` for the rig and noise."""

import json
from csv import DictReader

import numpy as np
import pytest

from hidden_effects import (MULTISINE, RIG, RIG_TOML, SEEDS, TEN_SEEDS, check_named,
                            diagnose_seeds, share_named)
from hydrajax.faces.cli import main
from hydrajax.workflows.diagnosis.data import write_time_series
from hydrajax.workflows.diagnosis.generator import generate_seeds
from hydrajax.workflows.diagnosis.records import heldout_mask

# (hidden effect, its strength, rival candidates)
CASES = [
    ("coulomb_friction", {"mu": 200.0}, ["cylinder_leakage"]),      # 4 % of P_S A
    ("valve_lap", {"lap": -3e-5}, ["valve_leakage"]),                # 3 % of L overlap
    ("valve_leakage", {"x0": 2e-5, "k": 0.3}, ["valve_lap"]),        # x_0 = 2 % of L
]
NONE_CANDIDATES = ["coulomb_friction", "cylinder_leakage", "valve_lap"]


#: Seed 0 of each case. Coulomb friction (1.5 min on two cores) runs under -m
#: expensive: the default suite names it on the independent simulator's record
#: (test_diagnose_independent.py).
DEFAULT_CASES = [pytest.param(*c, id=c[0],
                              marks=[pytest.mark.expensive] * (c[0] == "coulomb_friction"))
                 for c in CASES]


@pytest.mark.parametrize("name, strength, rivals", DEFAULT_CASES)
def test_hidden_effect_is_named(name, strength, rivals):
    # one seed here; ten under -m expensive (test_named_in_nine_of_ten_seeds)
    (rep,) = diagnose_seeds({name: strength}, MULTISINE, [name] + rivals, SEEDS[:1])
    check_named(rep, name, strength)


def test_clean_data_answers_none():
    for rep in diagnose_seeds({}, MULTISINE, NONE_CANDIDATES):
        assert rep["effect"] == "none"
        assert rep["effects"] == []
        assert rep["gap_after"] < 1.3


@pytest.mark.expensive
@pytest.mark.parametrize("seeds", [SEEDS[:1], SEEDS], ids=["seed0", "three_seeds"])
def test_leak_and_spool_lag_are_alternatives_on_the_slow_multisine(seeds):
    # On a mass-damper load P_L ~ (b v + m a)/A, so a cross-port leak R_ip P_L takes
    # R_ip b/A^2 off the flow gain (absorbed by alpha) and acts as a spool lag
    # tau = R_ip m/A^2 (0.48 ms here) as long as compressibility plays no part: on the
    # slow multisine the two fit alike and the report must name one and list the
    # other in "alternatives" (the resonance record tells them apart). Three times
    # the nominal leak: the nominal one leaves this 200-row record's baseline at
    # the noise floor (held-out gap about 1.10 against the bound 1.16)
    R_ip = 6e-12
    tau_equiv = R_ip * RIG.m / RIG.A1 ** 2
    other = {"cylinder_leakage": "spool_dynamics", "spool_dynamics": "cylinder_leakage"}
    # seed 0 here (the suite's time); the three seeds under -m expensive
    for rep in diagnose_seeds({"cylinder_leakage": {"R_ip": R_ip}}, MULTISINE,
                              ["cylinder_leakage", "spool_dynamics"], seeds):
        assert rep["effect"] in other
        assert other[rep["effect"]] in rep["alternatives"][rep["effect"]]
        if rep["effect"] == "spool_dynamics":
            assert rep["parameters"]["spool_dynamics.tau"]["value"] == pytest.approx(
                tau_equiv, rel=0.3)
        assert rep["gap_after"] < 1.3


@pytest.mark.parametrize("seeds", [SEEDS[:1], pytest.param(SEEDS, marks=pytest.mark.expensive)],
                         ids=["seed0", "three_seeds"])
def test_two_hidden_effects_are_both_found(seeds):
    hidden = {"coulomb_friction": {"mu": 200.0}, "valve_lap": {"lap": -3e-5}}
    for rep in diagnose_seeds(hidden, MULTISINE, ["coulomb_friction", "valve_lap",
                                                  "cylinder_leakage"], seeds):
        assert sorted(rep["effects"]) == ["coulomb_friction", "valve_lap"]
        assert rep["gap_after"] < 1.3
        for name, strength in hidden.items():
            for k, v in strength.items():
                est = rep["parameters"][f"{name}.{k}"]
                assert abs(est["value"] - v) < 5 * est["standard_error"] + 0.1 * abs(v)


def test_cli_diagnose_then_predict_reproduces_the_gap(tmp_path):
    # the written model must carry every fitted value: `predict --initial-state model`
    # on the diagnosed record gives the held-out gap of the diagnosis (here with the
    # adaptive solver instead of the fits' fixed-step RK4)
    kind, duration, rate = MULTISINE
    (data,) = generate_seeds(RIG, kind, {"coulomb_friction": {"mu": 200.0}}, [5],
                             duration=duration, rate=rate)
    csv, rig = tmp_path / "record.csv", tmp_path / "rig.toml"
    write_time_series(csv, data)
    rig.write_text(RIG_TOML)
    out = tmp_path / "diag"
    assert main(["diagnose", str(csv), "--rig", str(rig), "--out", str(out), "--effects",
                 "coulomb_friction,cylinder_leakage", "--no-figures"]) == 0
    doc = json.loads((out / "diagnosis.json").read_text())
    assert doc["effect"] == "coulomb_friction" and doc["gap_after"] < 1.3
    assert doc["substeps"] == doc["substep_check"]["substeps"] and not doc["warnings"]
    assert max(doc["integration_error"]["final"].values()) < 0.25  # sigma
    held = heldout_mask(data.t.size, 0.3)

    def heldout_gap(start):
        pred_csv = tmp_path / f"predicted_{start}.csv"
        assert main(["predict", str(out / "model.toml"), "--input", str(csv), "--out",
                     str(pred_csv), "--initial-state", start]) == 0
        # the record's columns as read, then the predictions
        with open(pred_csv, newline="") as f:
            rows = list(DictReader(f))
        assert list(rows[0]) == ["t", "xv", "xp", "P1", "P2", "x_p_predicted [m]",
                                 "P_1_predicted [Pa]", "P_2_predicted [Pa]"]
        np.testing.assert_array_equal([float(r["t"]) for r in rows], data.t)
        pred = {c: np.array([float(r[f"{c}_predicted [{u}]"]) for r in rows])
                for c, u in (("x_p", "m"), ("P_1", "Pa"), ("P_2", "Pa"))}
        z = np.concatenate([(pred["x_p"] - data.xp)[held] / 1e-6,
                            (pred["P_1"] - data.P1)[held] / 2e4,
                            (pred["P_2"] - data.P2)[held] / 2e4])
        return float(np.sqrt(np.mean(z ** 2)))

    assert heldout_gap("model") == pytest.approx(doc["gap_after"], rel=0.05)
    # from the mean of the first rows (what a new record gets) the position integrates
    # the start's small pressure error: still a finite prediction of every row
    assert np.isfinite(heldout_gap("data"))


@pytest.mark.expensive
@pytest.mark.parametrize("name, strength, rivals", CASES, ids=[c[0] for c in CASES])
def test_named_in_nine_of_ten_seeds(name, strength, rivals):
    reports = diagnose_seeds({name: strength}, MULTISINE, [name] + rivals, TEN_SEEDS)
    assert share_named(reports, name) >= 0.9


@pytest.mark.expensive
def test_clean_data_answers_none_in_nine_of_ten_seeds():
    reports = diagnose_seeds({}, MULTISINE, NONE_CANDIDATES, TEN_SEEDS)
    assert share_named(reports, "none") >= 0.9
