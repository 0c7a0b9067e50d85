"""Diagnosis of records hydrajax did not generate: the simulator of ``independent_rig``
(plain scipy, its own excitations, the command linear between samples), through
the CSV a user would hand to ``hydrajax diagnose``.

Between the samples the recorded command is unknown; hydrajax interpolates it by
a cubic spline unless the rig file says otherwise, the simulator linearly, which moves x_p by up to 1.5 σ on the
multisine record — a real mismatch that the score tests find significant
(spool lag, cross-port leakage) on every clean record. The decision must still
say "none" there, because the baseline's held-out residuals are at the noise
floor (``docs/diagnosis.md``, the decision rule).

Default suite: the multisine record (0.8 s at 250 Hz) clean in two seeds and
with two hidden effects; the rig option ``command_between_samples = "linear"``
against the simulator's trajectories; glitches with ``robust``. ``-m
expensive``: the diagnosis with the linear option, the glitched record by
least squares, ten seeds of every case, and the issue's 4 s at 1 kHz records.
The strong spool lag on the resonance record is in
``test_diagnose_independent_lag.py`` (a file of its own, so that the two test
workers share the load)."""

import numpy as np
import pytest

import independent_rig as ir
import jax.numpy as jnp

from hidden_effects import RIG, RIG_TOML
from hydrajax.kernel.simulate import simulate
from hydrajax.workflows.diagnosis import TimeSeries, diagnose_record_file
from hydrajax.workflows.diagnosis.generator import TRUTH_SETTINGS, truth_plant

MULTISINE = ("multisine", 0.8, 250.0)
RESONANCE = ("resonance", 0.5, 800.0)
LONG = ("multisine", 4.0, 1000.0)
SEEDS = (0, 1, 2)
TEN_SEEDS = tuple(range(10))
#: (hidden effect, excitation, candidates): the library's six effects, each on the
#: excitation that shows it (the resonance lines for a compressibility or lag effect)
CASES = [
    ("coulomb_friction", MULTISINE, ["coulomb_friction", "valve_lap", "cylinder_leakage"]),
    ("valve_lap", MULTISINE, ["valve_lap", "valve_leakage", "coulomb_friction"]),
    ("valve_leakage", MULTISINE, ["valve_leakage", "valve_lap", "coulomb_friction"]),
    ("cylinder_leakage", RESONANCE, ["cylinder_leakage", "spool_dynamics", "entrained_air"]),
    ("spool_dynamics", RESONANCE, ["spool_dynamics", "cylinder_leakage", "entrained_air"]),
    ("entrained_air", RESONANCE, ["entrained_air", "spool_dynamics", "cylinder_leakage"]),
]
ALL = None  # every candidate of the library


def diagnose_independent(tmp_path, hidden, excitation, candidates, seeds, *, edit=None,
                         robust=False, rig_options=""):
    """One report per noise seed of the independent record (one simulation);
    ``edit(record)`` may change a record before it is written; ``rig_options``
    is appended to the rig file."""
    kind, duration, rate = excitation
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_TOML + rig_options)
    out = []
    for seed, rec in zip(seeds, ir.records(kind, hidden, seeds, duration=duration, rate=rate)):
        if edit is not None:
            edit(rec)
        csv = ir.write_csv(tmp_path / f"{kind}_{seed}.csv", rec)
        out.append(diagnose_record_file(csv, rig, effects=candidates, robust=robust))
    return out


def named(rep, name, floor=None):
    """The report names ``name`` alone and ends within ``floor`` × the noise floor
    (``None``: within a quarter of the baseline's gap).

    The issue's 1.2 is asked of records sampled at 1 kHz or more: at 250 Hz the
    command's shape between samples (linear here, a spline in hydrajax) is
    itself a misfit — friction, seed 0: gap after 1.33 on the linear-command
    record, 0.93 on the same record simulated with the spline command."""
    if rep["effect"] != name or rep["effects"] != [name]:
        return False
    return rep["gap_after"] <= (0.25 * rep["gap_before"] if floor is None else floor)


def test_clean_records_answer_none(tmp_path):
    # two seeds here; ten under -m expensive (test_clean_records_answer_none_in_nine_of_ten_seeds)
    for rep in diagnose_independent(tmp_path, {}, MULTISINE, ALL, SEEDS[:2]):
        assert rep["effect"] == "none", (rep["effect"], rep["gap_before"])
        assert rep["effects"] == []
        # the noise floor decided it: the baseline's held-out gap is below the bound
        assert rep["gap_before"] <= rep["noise_floor_gap"] < 1.2
        assert rep["at_noise_floor"][0]


@pytest.mark.parametrize("name", ["coulomb_friction", "valve_lap"])
def test_hidden_effect_is_named(tmp_path, name):
    _, excitation, candidates = next(c for c in CASES if c[0] == name)
    (rep,) = diagnose_independent(tmp_path, {name: ir.NOMINAL[name]}, excitation, candidates,
                                  SEEDS[:1])
    assert named(rep, name), (rep["effect"], rep["effects"], rep["gap_after"])
    for k, v in ir.NOMINAL[name].items():
        est = rep["parameters"][f"{name}.{k}"]
        assert abs(est["value"] - v) < 5 * est["standard_error"] + 0.1 * abs(v)


@pytest.mark.parametrize("hidden", [{}, {"coulomb_friction": {"mu": 200.0}},
                                    {"spool_dynamics": {"tau": 5e-3}}],
                         ids=["clean", "friction", "spool_lag"])
def test_linear_command_option_matches_the_independent_simulator(hidden):
    # hydrajax's plant driven by the command linear between samples against the
    # independent simulator's record (noise-free): the same trajectory
    t, u, xp, p1, p2 = ir.simulate("multisine", hidden, duration=0.8, rate=250.0)
    data = TimeSeries(t, u, xp, p1, p2)
    res = simulate(truth_plant(RIG, data.command("linear"), hidden), jnp.asarray(t),
                   TRUTH_SETTINGS)
    y = np.asarray(res.states)
    assert np.max(np.abs(y[:, 0] - xp)) < 1e-3 * ir.NOISE["x_p"]
    assert np.max(np.abs(y[:, 2] - p1)) < 1e-3 * ir.NOISE["P_1"]
    # while the spline through the same samples is a misfit of the order of the noise
    spline = simulate(truth_plant(RIG, data.command("spline"), hidden), jnp.asarray(t),
                      TRUTH_SETTINGS)
    assert np.max(np.abs(np.asarray(spline.states)[:, 0] - xp)) > 0.5 * ir.NOISE["x_p"]


@pytest.mark.expensive
def test_linear_command_option_removes_the_interpolation_misfit(tmp_path):
    # friction, seed 0: with the default spline the gap ends at 1.33 (the
    # command's shape between samples); told that the command is linear
    # between samples, the model ends within the issue's 1.2 of the floor
    (rep,) = diagnose_independent(tmp_path, {"coulomb_friction": ir.NOMINAL["coulomb_friction"]},
                                  MULTISINE, ["coulomb_friction", "valve_lap", "cylinder_leakage"],
                                  SEEDS[:1], rig_options='[options]\ncommand_between_samples = '
                                                         '"linear"\n')
    assert named(rep, "coulomb_friction", floor=1.2), (rep["effects"], rep["gap_after"])
    est = rep["parameters"]["coulomb_friction.mu"]
    assert abs(est["value"] - 200.0) < 5 * est["standard_error"] + 10.0


GLITCHES = {"P1": ((30, 3e6), (77, 3e6), (101, 3e6)), "xp": ((55, 2e-3),)}  # 150 σ, 2000 σ


def _glitch(rec):
    for column, rows in GLITCHES.items():
        for row, jump in rows:
            rec[column][row] += jump


GLITCH_CASE = ({"valve_lap": ir.NOMINAL["valve_lap"]},
               ["valve_lap", "valve_leakage", "coulomb_friction"])


@pytest.mark.expensive
def test_glitches_pull_least_squares_off(tmp_path):
    # the record of test_robust_down_weights_glitches_and_names_the_effect by
    # plain least squares: no effect found, or the gap left far above the floor
    hidden, candidates = GLITCH_CASE
    (plain,) = diagnose_independent(tmp_path, hidden, MULTISINE, candidates, SEEDS[:1],
                                    edit=_glitch)
    assert plain["effect"] != "valve_lap" or plain["gap_after"] > 1.2
    assert plain["robust"] is None


def test_robust_down_weights_glitches_and_names_the_effect(tmp_path):
    # a 30 µm overlap and four glitches inside the physical range (a pressure
    # spike of 3 MPa, a position jump of 2 mm): least squares is pulled off by
    # them (no effect found, the gap left far above the floor); Huber weights
    # from the model that explains the record list exactly the glitched rows
    # among those beyond 3 robust sd and name the overlap
    # (the same record by least squares: test_glitches_pull_least_squares_off)
    hidden, candidates = GLITCH_CASE
    (rep,) = diagnose_independent(tmp_path, hidden, MULTISINE, candidates, SEEDS[:1],
                                  edit=_glitch, robust=True)
    assert named(rep, "valve_lap")
    rob = rep["robust"]
    assert rob["threshold"] == 3.0
    for column, name in (("P1", "P_1"), ("xp", "x_p")):
        assert {r for r, _ in GLITCHES[column]} <= set(rob["rows"][name])
    # besides the glitches, at most a few ordinary samples beyond 3 robust sd
    # (0.27 % of 200 per channel under Gaussian noise; the rest is model error)
    assert rob["count"] - 4 <= 4
    assert 0.8 < rob["scale"]["P_1"] < 1.5  # the stated 20 kPa is the pressure noise
    # the down-weighting is the Huber weight written as a larger noise level
    ch = rep["channel"]
    sigma = np.asarray(ch.sigma)
    # (w = c s/|z| on z², σ' = σ/√w: a 2000 σ jump at s ≈ 4 keeps w < 1/25)
    assert sigma[55, 0] > 5 * 1e-6 and sigma[30, 1] > 3 * 2e4
    assert sigma[10, 0] == 1e-6 and sigma[10, 1] == 2e4


@pytest.mark.expensive
@pytest.mark.parametrize("excitation", [MULTISINE, RESONANCE, LONG], ids=["multisine",
                                                                       "resonance", "long"])
def test_clean_records_answer_none_in_nine_of_ten_seeds(tmp_path, excitation):
    reports = diagnose_independent(tmp_path, {}, excitation, ALL, TEN_SEEDS)
    assert sum(r["effect"] == "none" for r in reports) >= 9


@pytest.mark.expensive
@pytest.mark.parametrize("name, excitation, candidates", CASES, ids=[c[0] for c in CASES])
def test_named_in_nine_of_ten_seeds(tmp_path, name, excitation, candidates):
    reports = diagnose_independent(tmp_path, {name: ir.NOMINAL[name]}, excitation, candidates,
                                   TEN_SEEDS)
    assert sum(named(r, name) for r in reports) >= 9


@pytest.mark.expensive
@pytest.mark.parametrize("name", ["coulomb_friction", "valve_lap", "valve_leakage"])
def test_named_within_the_issue_bound_on_long_records(tmp_path, name):
    # the issue's criterion on 4 s at 1 kHz (the motion effects; the others need
    # the resonance lines, which a 1 kHz record samples too coarsely for a linear
    # command: 12 samples per period at 86 Hz)
    _, _, candidates = next(c for c in CASES if c[0] == name)
    reports = diagnose_independent(tmp_path, {name: ir.NOMINAL[name]}, LONG, candidates,
                                   TEN_SEEDS)
    assert sum(named(r, name, floor=1.2) for r in reports) >= 9
