"""Excitation design (``hydrajax.workflows.design``, ``hydrajax design``).

* the criterion's gradient with respect to the excitation against central finite
  differences;
* a known optimum: the time constant τ of y' = (u − y)/τ under a unit sine is best
  measured at ω = 1/τ (closed form), found by the same criterion and optimiser code;
* the CLI (one small design of a valve-current command, shared by the tests
  below): the files, the limits checked on an adaptive simulation of the
  written command, ``command.csv`` read by the diagnosis' record reader with noisy
  channels added, bad input;
* a current command's criterion equals the spool command's (the gain's
  sensitivity column is α's, scaled);
* detection power at reduced size: the leak hidden in a record of the independent
  simulator (``independent_rig``, plain scipy) under a 10-step design for the
  leak/spool-lag pair is named in both of two seeds, and less often under the
  built-in multisine; the lag is named on the design too;
* ``-m expensive``: the leak vs spool-lag pair diagnosed on the independent
  simulator's records under the 100-step design, ten seeds counted.
"""

import csv
import dataclasses
import json

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import independent_rig as ir
from hidden_effects import RIG, RIG_TOML
from hydrajax.faces.cli import main
from hydrajax.kernel.simulate import simulate
from hydrajax.workflows.design import Limits, criterion as cr, rig_design as rd
from hydrajax.workflows.design.excitation import (MultisineGrid, frequency_grid, padded,
                                                  schroeder_phases)
from hydrajax.workflows.design.limits import penalty
from hydrajax.workflows.diagnosis.data import read_rig_file, read_time_series, write_time_series
from hydrajax.workflows.diagnosis.generator import (TRUTH_SETTINGS, SumOfSines, excitation,
                                                    hydraulic_frequency, truth_plant)
from hydrajax.workflows.diagnosis.records import TimeSeries


# ------------------------------------------------------------------ gradient
def test_criterion_gradient_matches_central_differences():
    # a short record (0.25 s at 200 Hz), three lines, two effects and the calibration;
    # the gradient is the forward-mode one optimistix uses (autodiff_mode="fwd")
    duration, rate = 0.25, 200.0
    ts = np.arange(int(duration * rate)) / rate
    obs = rd.rig_observer(RIG, ["cylinder_leakage", "spool_dynamics"],
                          {"cylinder_leakage": 2e-12, "spool_dynamics": 5e-3}, ts, 8)
    grid = MultisineGrid(frequency_grid(4.0, 50.0, 3), RIG.L / 3)
    limits = Limits(spool=0.6 * RIG.L)  # active: the start's peak is 0.8 L
    bounds = limits.bounds(RIG, 50.0)

    def pen(x, signal, states):
        return penalty(limits, bounds, signal, states, duration, ts.size)

    fn = cr.objective(obs, jnp.zeros(len(obs.names)), obs.n_interest, grid.signal, pen)

    # one compiled program gives the criterion and the penalty, and their forward-mode
    # gradients (the objective is −criterion + penalty)
    def parts(x):
        _, (c, p) = fn(x)
        v = jnp.stack([c, p])
        return v, v

    both = jax.jit(jax.jacfwd(parts, has_aux=True))
    x0 = jnp.asarray(grid.parameters(np.full(3, 0.8 * RIG.L / 3), schroeder_phases(3)))
    grad, v0 = both(x0)
    assert float(v0[1]) > 0  # the penalty takes part
    grad = np.asarray(grad)
    h = 1e-5
    fd = np.stack([(np.asarray(both(x0.at[k].add(h))[1]) - np.asarray(both(x0.at[k].add(-h))[1]))
                   / (2 * h) for k in range(x0.size)], axis=1)
    # measured: 3.9e-9 (criterion) and 5.2e-11 (penalty) of the largest component (RK4 is
    # smooth in x: the differences are rounding and O(h²) only); asserted: 1e-6
    for part in range(2):
        scale = np.max(np.abs(fd[part]))
        assert scale > 0.01
        np.testing.assert_allclose(grad[part], fd[part], rtol=0, atol=1e-6 * scale)


# ------------------------------------------------------------------ known optimum
def test_first_order_time_constant_is_best_measured_at_omega_one_over_tau():
    # y' = (sin ωt − y)/τ from its steady state, observed at 100 Hz for 10 s; θ = τ0 (1 + u).
    # Steady state: |∂y/∂τ| = ω/(1 + τ²ω²), largest at ω = 1/τ. The noise of sample k
    # has standard deviation 1/sqrt(w_k), w a Hann window sin²(πt/T): with a flat
    # weight the finite record adds a ripple of relative size ~1/(ωT) to the
    # information, which on this flat peak moves the argmax by about 3 % (measured:
    # ωτ = 1.033); the window's ripple is ~1/(ωT)³. Information: Σ w_k τ0² (∂y/∂τ)²
    # ≈ (N/4) τ0² ω²/(1 + τ²ω²)², = N/16 at the optimum.
    tau0, rate, duration = 0.05, 100.0, 10.0
    ts = jnp.arange(int(rate * duration)) / rate
    root_w = jnp.sin(jnp.pi * ts / duration)

    def observe(log_omega, u):
        w = jnp.exp(log_omega[0])
        tau = tau0 * (1 + u[0])
        y0 = -w * tau / (1 + (w * tau) ** 2)
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(lambda t, y, a: (jnp.sin(w * t) - y) / tau), diffrax.Tsit5(),
            0.0, ts[-1], 1e-3, y0, saveat=diffrax.SaveAt(ts=ts),
            stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12),
            adjoint=diffrax.ForwardMode(), max_steps=100_000)
        return sol.ys * root_w, None

    fn = cr.objective(observe, jnp.zeros(1), 1, lambda x: x)
    x0 = jnp.array([np.log(0.3 / tau0)])
    res = cr.optimise(fn, x0, rtol=1e-8, atol=1e-8, max_steps=50, autodiff_mode="fwd")
    omega = float(np.exp(res.x[0]))
    assert res.result == "successful"
    assert omega * tau0 == pytest.approx(1.0, abs=0.01)  # measured 0.99993, 8 steps
    assert res.criterion == pytest.approx(np.log(ts.size / 16), abs=0.01)
    # and the start was not already there
    assert float(fn(x0)[1][0]) < res.criterion - 0.5


# ------------------------------------------------------------------ the CLI
STRENGTHS = "cylinder_leakage.R_ip=2e-12,spool_dynamics.tau=5e-3"
DURATION, RATE = 0.4, 250.0
#: The CLI design's rig is driven by current: ±10 mA opens the spool to ±L.
RATED_CURRENT = 0.01  # [A]
CURRENT_RIG_TOML = RIG_TOML.replace("L = 1e-3", f"L = 1e-3\nrated_current = {RATED_CURRENT}")
SPOOL_LIMIT = 0.45e-3  # [m]: every flat start (amplitude sums 0.8, 1.2, 1.6 L) violates it
PRESSURE_MARGIN = 0.35  # chamber pressures within [3.5, 6.5] MPa


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    rig = tmp / "rig.toml"
    rig.write_text(CURRENT_RIG_TOML)
    out = tmp / "out"
    code = main(["design", "--rig", str(rig), "--command", "i",
                 "--effects", "cylinder_leakage,spool_dynamics",
                 "--duration", f"{DURATION} s", "--rate", f"{RATE} Hz", "--out", str(out),
                 "--strengths", STRENGTHS, "--lines", "4", "--max-steps", "3",
                 "--spool-limit", f"{SPOOL_LIMIT} m", "--pressure-margin", str(PRESSURE_MARGIN),
                 "--no-cache"])
    assert code == 0
    return out


def _report_command(doc):
    """The multisine of design.json as a SumOfSines, padded with zero lines to the
    design's six (the resonance excitation's count), so that its simulations reuse
    the programs the design compiled."""
    e = doc["excitation"]
    cmd = SumOfSines(*(jnp.asarray(e[k]) for k in ("amplitudes_m", "frequencies_Hz",
                                                  "phases_rad")), e["ramp_time_s"])
    return padded(cmd, 6)


def _command(out):
    """(t [s], x_v [m]) of command.csv, whose command is the valve current."""
    with open(out / "command.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "i"]
    t, i = np.array(rows[1:], float).T
    assert np.max(np.abs(i)) <= RATED_CURRENT  # amperes, not metres
    return t, i * RIG.L / RATED_CURRENT


def test_cli_writes_the_command_the_report_and_the_figure(designed):
    for name in ("command.csv", "design.json", "design.png"):
        assert (designed / name).stat().st_size > 0
    doc = json.loads((designed / "design.json").read_text())
    t, xv = _command(designed)
    np.testing.assert_allclose(t, np.arange(int(DURATION * RATE)) / RATE, rtol=0, atol=1e-15)
    # the csv is the report's multisine, evaluated here with numpy
    e = doc["excitation"]
    a, f, ph = (np.asarray(e[k]) for k in ("amplitudes_m", "frequencies_Hz", "phases_rad"))
    x = (np.sin(2 * np.pi * f[None, :] * t[:, None] + ph[None, :]) @ a) * (
        1 - np.exp(-t / e["ramp_time_s"]))
    np.testing.assert_allclose(xv, x, rtol=0, atol=1e-12)
    assert doc["optimiser"]["steps"] == 3 and doc["optimiser"]["result"]
    assert set(doc["comparison"]) == {"designed", "start", "multisine", "resonance"}
    for k in ("designed", "multisine", "resonance"):
        assert set(doc["comparison"][k]["snr"]) == {"cylinder_leakage.R_ip",
                                                    "spool_dynamics.tau"}
    assert doc["criterion"]["designed"] == doc["comparison"]["designed"]["criterion"]
    assert doc["command"] == {"column": "i", "unit": "A",
                              "spool_position_per_unit": RIG.L / RATED_CURRENT}


def test_designed_record_respects_the_limits(designed):
    doc = json.loads((designed / "design.json").read_text())
    # the start violated the spool limit: the test can fail
    assert not doc["comparison"]["start"]["within_limits"]
    assert doc["comparison"]["designed"]["within_limits"]
    t, _ = _command(designed)
    e = doc["excitation"]
    a, f, ph = (np.asarray(e[k]) for k in ("amplitudes_m", "frequencies_Hz", "phases_rad"))
    # the command on a fine grid, and its rate, with numpy
    tf = np.linspace(0, DURATION, 20_001)
    s = np.sin(2 * np.pi * f[None, :] * tf[:, None] + ph[None, :]) @ a
    c = np.cos(2 * np.pi * f[None, :] * tf[:, None] + ph[None, :]) @ (2 * np.pi * f * a)
    ramp = 1 - np.exp(-tf / e["ramp_time_s"])
    x = s * ramp
    dx = c * ramp + s * np.exp(-tf / e["ramp_time_s"]) / e["ramp_time_s"]
    assert np.max(np.abs(x)) <= SPOOL_LIMIT
    assert np.max(np.abs(dx)) <= RIG.L * 2 * np.pi * min(1.25 * hydraulic_frequency(RIG), RATE / 4) * 1.0001
    # the predicted record: the generator's truth plant with both effects, adaptive solve
    cmd = _report_command(doc)
    for hidden in ({"cylinder_leakage": {"R_ip": 2e-12}, "spool_dynamics": {"tau": 5e-3}}, {}):
        res = simulate(truth_plant(RIG, cmd, hidden), jnp.asarray(t), TRUTH_SETTINGS)
        y = np.asarray(res.states)
        assert np.max(np.abs(y[:, 0])) <= RIG.stroke / 2 - 0.1 * RIG.stroke
        margin = PRESSURE_MARGIN * (RIG.PS - RIG.PR)
        assert np.min(y[:, 2:4]) >= RIG.PR + margin
        assert np.max(y[:, 2:4]) <= RIG.PS - margin
    lim = doc["limits"]
    assert lim["spool"]["bound"] == SPOOL_LIMIT and lim["spool"]["ok"]
    assert lim["spool"]["extreme"] == pytest.approx(np.max(np.abs(x)), rel=1e-3)


def test_command_csv_is_a_diagnosis_record_once_measured(designed, tmp_path):
    t, xv = _command(designed)
    i = np.loadtxt(designed / "command.csv", delimiter=",", skiprows=1)[:, 1]
    doc = json.loads((designed / "design.json").read_text())
    cmd = _report_command(doc)
    res = simulate(truth_plant(RIG, cmd, {"cylinder_leakage": {"R_ip": 2e-12}}),
                   jnp.asarray(t), TRUTH_SETTINGS)
    y = np.asarray(res.states)
    rng = np.random.default_rng(0)
    record = TimeSeries(t, None, y[:, 0] + rng.normal(0, 1e-6, t.size),
                        y[:, 2] + rng.normal(0, 2e4, t.size), y[:, 3] + rng.normal(0, 2e4, t.size),
                        i=i)
    path = tmp_path / "record.csv"
    write_time_series(path, record)
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text(CURRENT_RIG_TOML)
    rig = read_rig_file(rig_file).rig()
    data = read_time_series(path, rig)
    np.testing.assert_array_equal(data.t, t)
    np.testing.assert_array_equal(data.i, i)
    assert data.command_column == "i" and data.measured == ("xp", "P1", "P2")
    # the spool position the diagnosis drives its model with is the designed one
    np.testing.assert_allclose(rig.command_gain("i") * data.i, xv, rtol=1e-12, atol=1e-18)


def test_a_current_command_has_the_spool_commands_information():
    """With the current's gain K_i calibrated in place of α, the effects' profiled
    information is the spool command's: below the spool's saturation x_v = K_i i
    and the flow is α x_v φ(ΔP), so ∂y/∂ln K_i = ∂y/∂ln α (same column, same
    Schur complement)."""
    rig = dataclasses.replace(RIG, rated_current=RATED_CURRENT)
    duration, rate = 0.25, 200.0
    ts = np.arange(int(duration * rate)) / rate
    grid = MultisineGrid(frequency_grid(4.0, 50.0, 3), rig.L / 3)
    signal = grid.signal(jnp.asarray(grid.parameters(np.full(3, 0.25 * rig.L),
                                                     schroeder_phases(3))))
    s = {}
    for command in ("xv", "i"):
        obs = rd.rig_observer(rig, ["cylinder_leakage", "spool_dynamics"],
                              {"cylinder_leakage": 2e-12, "spool_dynamics": 5e-3}, ts, 8,
                              command=command)
        s[command] = np.asarray(cr.information_jit(obs, signal, jnp.zeros(len(obs.names)),
                                                   obs.n_interest)[0])
        assert ("valve.current_gain" in obs.names) == (command == "i")
        assert ("valve.alpha" in obs.names) == (command == "xv")
    np.testing.assert_allclose(s["i"], s["xv"], rtol=1e-6)


def test_a_current_design_needs_the_rated_current(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_TOML)
    code = main(["design", "--rig", str(rig), "--command", "i", "--effects", "valve_lap",
                 "--duration", "0.5", "--rate", "400", "--out", str(tmp_path / "o"), "--no-cache"])
    assert code == 2
    assert "rated_current" in capsys.readouterr().err


def test_cli_refuses_an_unknown_effect(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_TOML)
    code = main(["design", "--rig", str(rig), "--effects", "cylinder_leakage,spool_lag",
                 "--duration", "0.5", "--rate", "400", "--out", str(tmp_path / "o"), "--no-cache"])
    assert code == 2
    err = capsys.readouterr().err
    assert "unknown effect 'spool_lag'" in err
    assert "'spool_dynamics'" in err and "'valve_lap'" in err


def test_cli_refuses_a_bad_quantity_and_strength(tmp_path, capsys):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_TOML)
    base = ["design", "--rig", str(rig), "--effects", "valve_lap", "--out", str(tmp_path / "o"),
            "--no-cache"]
    assert main(base + ["--duration", "0.5 m", "--rate", "400"]) == 2
    assert "--duration '0.5 m'" in capsys.readouterr().err
    assert main(base + ["--duration", "0.5", "--rate", "400", "--strengths",
                        "valve_lap.width=1e-5"]) == 2
    err = capsys.readouterr().err
    assert "'width'" in err and "['lap']" in err


# ------------------------------------------------------------------ detection power
# The pair the slow multisine (0.8 s at 250 Hz) tells apart in 5 of 10 seeds
# (docs/diagnosis.md): a design for both at their nominal strengths, on the same
# record length and rate, then the diagnosis on records made with it.
PAIR = ["cylinder_leakage", "spool_dynamics"]
PAIR_STRENGTHS = {"cylinder_leakage": 2e-12, "spool_dynamics": 5e-3}


@pytest.fixture(scope="module")
def pair_design():
    d = rd.design_excitation(RIG, PAIR, 0.8, 250.0, strengths=PAIR_STRENGTHS)
    assert d.assessments["designed"].within_limits
    return d


def named_in_seeds(signal, hidden, name, seeds, duration=0.8, rate=250.0):
    """Seeds (noise realisations of one record commanded by the samples of ``signal``)
    in which the diagnosis names ``name`` first and ends below 1.3 × the noise floor.

    The records come from ``independent_rig`` (plain scipy, no hydrajax code), which
    plays the command linear between its samples, as a rig's output stage may; the
    diagnosis is told so (``command_between_samples = "linear"``)."""
    from hydrajax.workflows.diagnosis import diagnose_time_series

    t = np.arange(int(round(duration * rate))) / rate
    xv = np.asarray(jax.vmap(signal)(jnp.asarray(t)))
    rig = dataclasses.replace(RIG, command_between_samples="linear")
    hits = 0
    for rec in ir.records(xv, hidden, seeds, duration=duration, rate=rate):
        rep = diagnose_time_series(TimeSeries(rec["t"], rec["xv"], rec["xp"], rec["P1"],
                                              rec["P2"]), rig, effects=PAIR)
        hits += rep["effect"] == name and rep["gap_after"] < 1.3
    return hits


@pytest.fixture(scope="module")
def pair_design_ten_steps():
    """The pair's design stopped after 10 optimiser steps (criterion 10.99 against
    11.31 after 100 and the multisine's 5.63, measured 2026-12-21): the default
    suite's reduced size."""
    d = rd.design_excitation(RIG, PAIR, 0.8, 250.0, strengths=PAIR_STRENGTHS, max_steps=10)
    assert d.assessments["designed"].within_limits
    return d


def test_designed_excitation_names_a_leak_the_multisine_misses(pair_design_ten_steps):
    """Detection power at reduced size: the nominal leak hidden in two noise seeds of
    the independent simulator's record under the designed command and under the
    built-in multisine of the same length and rate (candidates: the leak and the spool
    lag). Measured 2026-12-21: designed 2 of 2 (gap before 3.04 / 3.12, after 0.90 /
    0.99, no alternative listed), multisine 0 of 2 ("none", gap 1.09 / 1.13); ``-m
    expensive`` counts ten seeds on the 100-step design. The lag hidden in the designed
    record is named too (gap 28.1 → 0.90): the design did not buy the leak with the lag."""
    design = pair_design_ten_steps
    leak = {"cylinder_leakage": {"R_ip": 2e-12}}
    designed = named_in_seeds(design.signal, leak, "cylinder_leakage", (0, 1))
    multisine = named_in_seeds(excitation("multisine", RIG, 0.8, np.random.default_rng(0)),
                               leak, "cylinder_leakage", (0, 1))
    assert designed == 2 and multisine < designed, (designed, multisine)
    assert named_in_seeds(design.signal, {"spool_dynamics": {"tau": 5e-3}}, "spool_dynamics",
                          (0,)) == 1


@pytest.mark.expensive
def test_designed_excitation_names_the_leak_in_nine_of_ten_seeds(pair_design):
    # passes on the independent simulator's records (2026-12-21, both tests 280 s); on
    # hydrajax's truth plant before: 10 of 10, R_ip 1.89-1.99e-12, no alternatives listed
    assert named_in_seeds(pair_design.signal, {"cylinder_leakage": {"R_ip": 2e-12}},
                          "cylinder_leakage", range(10)) >= 9


@pytest.mark.expensive
def test_designed_excitation_names_the_spool_lag_in_nine_of_ten_seeds(pair_design):
    # before the lag's refit tried further starts (spool_dynamics.LAG_STARTS): 0 of 3,
    # the fit from 1 ms slid to tau -> 0 with beta lowered (gap 10.5, the leak named)
    assert named_in_seeds(pair_design.signal, {"spool_dynamics": {"tau": 5e-3}},
                          "spool_dynamics", range(10)) >= 9


def test_design_with_a_current_command_uses_the_program_cache(tmp_path, capsys):
    """``design --command i`` (the record's command column) once shadowed the
    sub-command's own name, so the CLI ran the design without the program cache and
    without its ``compiled programs`` line. The sub-command is now known by its own
    name: the cache is on and reported, here on a run refused at its first check."""
    code = main(["design", "--rig", str(tmp_path / "missing.toml"), "--command", "i",
                 "--effects", "cylinder_leakage", "--duration", "0.2 s", "--rate", "250 Hz",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    err = capsys.readouterr().err
    assert "missing.toml: no such file" in err
    assert "[hydrajax design] compiled programs: no programs through the cache" in err
