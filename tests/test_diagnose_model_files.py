"""Model files of `hydrajax diagnose`: the rig model round trip by parameter path, old
files still read, and the prediction convention of both formats (input columns kept,
`<quantity>_predicted [<unit>]` added, solver status by name)."""

import csv
import dataclasses
import tomllib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hidden_effects import RIG
from hydrajax.io import ConfigError
from hydrajax.io.model_files import FORMATS, PredictOptions, format_of
from hydrajax.io.tables import write_prediction
from hydrajax.workflows.diagnosis import TimeSeries
from hydrajax.workflows.diagnosis.data import write_time_series
from hydrajax.workflows.diagnosis.effects import system_effects
from hydrajax.workflows.diagnosis.model_files import (
    RIG_FORMAT,
    VALVE_FORMAT,
    read_rig_model,
    read_valve_model,
    write_rig_model,
    write_valve_model,
)
from hydrajax.workflows.diagnosis.static import StaticBenchModel
from hydrajax.workflows.diagnosis.time_series import plant_for
from hydrajax.workflows.fitting import leakage as lk
from hydrajax.workflows.fitting.bench import sweep_direction

N = 60
T = np.arange(N) / 250.0


def _record(xv, xp=0.0, p1=5e6, p2=5e6):
    return TimeSeries(T, np.broadcast_to(xv, T.shape), np.full(N, xp), np.full(N, p1),
                      np.full(N, p2), source="test record")


def _diagnosed_plant(data):
    """The rig's plant with every effect switched on at a distinct value, the calibrated
    parameters moved, the spool lag as a state and a fitted initial state."""
    plant = plant_for(RIG, data)
    for i, eff in enumerate(system_effects(RIG)):
        plant = eff.with_values(plant, [p.typical * (1.5 + 0.1 * i) if p.score else 0.45
                                        for p in eff.parameters])
    plant = system_effects(RIG, ["spool_dynamics"])[0].refit_variant(plant)
    return eqx.tree_at(lambda p: (p.flow_coefficient, p.cylinder.bulk_modulus, p.load.damping,
                                  p.load.mass, p.load.stiffness, p.initial_position,
                                  p.initial_velocity, p.initial_pressures),
                       plant, tuple(jnp.asarray(v) for v in (2.1e-5, 1.1e9, 2100.0, 21.0, 30.0,
                                                             1e-4, 2e-3, [5.1e6, 4.9e6])))


def _leaves(tree):
    return [np.asarray(a) for a in jax.tree.leaves(eqx.filter(tree, eqx.is_array))]


def test_rig_model_round_trip_by_path(tmp_path):
    data = _record(1e-5)
    model = _diagnosed_plant(data)
    path = tmp_path / "model.toml"
    write_rig_model(path, RIG, model, ["valve_lap", "coulomb_friction"])
    raw = tomllib.loads(path.read_text())
    assert raw["format"] == RIG_FORMAT and raw["model"]["effects"] == ["valve_lap",
                                                                       "coulomb_friction"]
    # each key holds the value at the model's own field
    for key, value in (("alpha", model.flow_coefficient), ("beta", model.cylinder.bulk_modulus),
                       ("b", model.load.damping), ("m", model.load.mass),
                       ("k", model.load.stiffness), ("lap", model.lap),
                       ("null_opening", model.null_opening),
                       ("leakage_gain", model.leakage_gain),
                       ("cylinder_leakage", model.cylinder.leakage_coefficient),
                       ("coulomb_friction", model.cylinder.coulomb_friction),
                       ("air_content", model.air_content),
                       ("spool_time_constant", model.spool_time_constant)):
        assert raw["model"][key] == float(value), key
    assert raw["model"]["spool_lag"] is True
    assert raw["initial"] == {"x_p": 1e-4, "v_p": 2e-3, "P_1": 5.1e6, "P_2": 4.9e6}

    rig, plant = read_rig_model(path, data, "model")
    assert rig == RIG and plant.spool_lag
    assert eqx.tree_equal(eqx.filter(plant, eqx.is_array, inverse=True),
                          eqx.filter(model, eqx.is_array, inverse=True))
    for a, b in zip(_leaves(plant), _leaves(model), strict=True):
        np.testing.assert_array_equal(a, b)
    # from the data: the start at rest at the record's first rows, every other value kept
    _, from_data = read_rig_model(path, data, "data")
    assert float(from_data.initial_position) == 0.0
    np.testing.assert_array_equal(np.asarray(from_data.initial_pressures), [5e6, 5e6])
    assert float(from_data.cylinder.coulomb_friction) == float(model.cylinder.coulomb_friction)


OLD_RIG_MODEL = """# Augmented rig model written by `hydrajax diagnose` (SI units).
format = "hydrajax.diagnosed_rig.v1"

[rig]
PS = 10000000.0
PR = 0.0
alpha = 2e-05
L = 0.001
A1 = 0.0005
A2 = 0.0005
V10 = 7e-05
V20 = 7e-05
stroke = 0.2
beta = 1000000000.0
m = 20.0
b = 2000.0
k = 0.0
fit = ["valve.alpha", "cylinder.beta", "load.b"]
friction_velocity = 0.002
leakage_gain = 0.3

[model]
alpha = 2.000579682652935e-05
beta = 1004937348.5993598
b = 2049.8116161066023
m = 20.0
k = 0.0
lap = -3.004954644076201e-05
null_opening = 0.0
leakage_gain = 0.3
cylinder_leakage = 0.0
coulomb_friction = 0.0
air_content = 0.0
spool_time_constant = 0.0
spool_lag = false
effects = ["valve_lap"]

# the state at the first row fitted to the diagnosed record
# (`predict --initial-state model`)
[initial]
x_p = -6.141091484598999e-07
v_p = 0.0
P_1 = 5005745.805728104
P_2 = 4995796.619887324
"""


def test_old_rig_model_file_reads(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text(OLD_RIG_MODEL)
    rig, plant = read_rig_model(path, _record(0.0), "model")
    assert rig == RIG
    assert float(plant.flow_coefficient) == 2.000579682652935e-05
    assert float(plant.cylinder.bulk_modulus) == 1004937348.5993598
    assert float(plant.lap) == -3.004954644076201e-05
    assert float(plant.initial_position) == -6.141091484598999e-07
    assert not plant.spool_lag
    bad = tmp_path / "bad.toml"
    bad.write_text(OLD_RIG_MODEL.replace("lap = -3", "lapp = -3"))
    with pytest.raises(ConfigError, match=r"bad.toml: model\.lapp: unknown key"):
        read_rig_model(bad, _record(0.0))


def test_rig_prediction_keeps_columns_and_names_the_status(tmp_path):
    # closed valve, equal pressures, no spring force: the piston stays where it starts
    model = tmp_path / "model.toml"
    write_rig_model(model, RIG, plant_for(RIG, _record(0.0)), [])
    record = tmp_path / "record.csv"
    write_time_series(record, _record(0.0, xp=3e-3, p1=4e6, p2=4e6))
    fmt = format_of(model)
    assert fmt is FORMATS[RIG_FORMAT] and fmt.written_by == "hydrajax diagnose"
    pred = fmt.predict(model, record, PredictOptions())
    assert pred.header == ("t", "xv", "xp", "P1", "P2")
    with open(record, newline="") as f:
        assert [tuple(r) for r in list(csv.reader(f))[1:]] == list(pred.rows)
    assert {k: u for k, (_, u) in pred.predicted.items()} == {"x_p": "m", "P_1": "Pa",
                                                              "P_2": "Pa"}
    assert pred.status == "status SUCCESS"
    # (within the adaptive solve's tolerance, rtol 1e-9)
    np.testing.assert_allclose(pred.predicted["x_p"][0], 3e-3, rtol=0, atol=1e-9)
    np.testing.assert_allclose(pred.predicted["P_1"][0], 4e6, rtol=0, atol=1.0)
    np.testing.assert_allclose(pred.predicted["P_2"][0], 4e6, rtol=0, atol=1.0)
    out = write_prediction(tmp_path / "pred.csv", pred)
    with open(out, newline="") as f:
        assert next(csv.reader(f)) == ["t", "xv", "xp", "P1", "P2", "x_p_predicted [m]",
                                       "P_1_predicted [Pa]", "P_2_predicted [Pa]"]

    # the valve held fully open drives the piston to the end of the stroke
    # (v = Q/A ≈ 0.09 m/s, half stroke 0.1 m): the solve stops there
    write_time_series(record, TimeSeries(np.arange(150) / 100.0, np.full(150, RIG.L),
                                         np.zeros(150), np.full(150, 5e6), np.full(150, 5e6)))
    assert fmt.predict(model, record, PredictOptions()).status == "status OUT_OF_STROKE"


def test_rig_prediction_from_the_model_state_needs_the_initial_table(tmp_path):
    model = tmp_path / "model.toml"
    model.write_text(OLD_RIG_MODEL[:OLD_RIG_MODEL.index("# the state")])
    record = tmp_path / "record.csv"
    write_time_series(record, _record(0.0))
    with pytest.raises(ConfigError, match=r"--initial-state model needs an \[initial\] table"):
        FORMATS[RIG_FORMAT].predict(model, record, PredictOptions(initial_state="model"))


def test_valve_model_round_trip_and_prediction(tmp_path):
    base = lk.symmetric_model(lk.LeakageParameters(3.4e-6, 5e-4, 0.6))
    nb, h, qp = 5e-5, 4e-4, 1e-6
    path = tmp_path / "model.toml"
    write_valve_model(path, StaticBenchModel(base, nb, h, qp), 2e7, 0.025, ["hysteresis"])
    model, supply, rated, rate = read_valve_model(path)
    assert rate is None  # written without a sample rate: static curves
    assert (float(model.null_bias), float(model.hysteresis), float(model.pilot_leakage)) == (
        nb, h, qp)
    assert (float(supply.supply_pressure), float(supply.return_pressure), rated) == (
        2e7, 0.0, 0.025)
    for f in dataclasses.fields(base.valve):
        np.testing.assert_array_equal(np.asarray(getattr(model.test.valve, f.name)),
                                      np.asarray(getattr(base.valve, f.name)), err_msg=f.name)

    currents = tmp_path / "currents.csv"
    currents.write_text("I [mA],note\n-2,a\n0,b\n0.5,c\n2,d\n")
    fmt = format_of(path)
    assert fmt is FORMATS[VALVE_FORMAT]
    pred = fmt.predict(path, currents, PredictOptions())
    assert pred.header == ("I [mA]", "note") and pred.rows[2] == ("0.5", "c")
    assert {k: u for k, (_, u) in pred.predicted.items()} == {"Q_S": "m^3/s", "P_L": "Pa"}
    # a rising sweep throughout: the valve sees x - x_b - h
    x = np.array([-2e-3, 0.0, 0.5e-3, 2e-3]) - nb - h
    sup = hj.Supply(2e7, 0.0)
    np.testing.assert_allclose(pred.predicted["Q_S"][0],
                               np.asarray(base.internal_leakage(x, sup)) + qp, rtol=1e-13)
    np.testing.assert_allclose(pred.predicted["P_L"][0], np.asarray(base.load_pressure(x, sup)),
                               rtol=1e-13)
    with pytest.raises(ConfigError, match=r"model.toml: --initial-state model applies to rig "
                                          r"models only"):
        fmt.predict(path, currents, PredictOptions(initial_state="model"))


def test_valve_model_with_a_rate_effect_simulates_the_rows_in_order(tmp_path):
    base = lk.symmetric_model(lk.LeakageParameters(3.4e-6, 5e-4, 0.6))
    model = StaticBenchModel(base, port_capacitance=1e-12, input_lag=0.05)
    path = tmp_path / "model.toml"
    write_valve_model(path, model, 2e7, 0.025, ["port_capacitance"])  # no sample rate
    currents = tmp_path / "currents.csv"
    x = np.r_[np.linspace(-5e-3, 5e-3, 40), np.linspace(5e-3, -5e-3, 40)]
    currents.write_text("I [A]\n" + "".join(f"{float(v)!r}\n" for v in x))
    fmt = format_of(path)
    with pytest.raises(ConfigError, match=r"rate effects \['input_lag', 'port_capacitance'\]"
                                          r".*give their sample rate with --rate HZ"):
        fmt.predict(path, currents, PredictOptions())
    with pytest.raises(ConfigError, match=r"--rate -5.0: expected rows per second > 0"):
        fmt.predict(path, currents, PredictOptions(rate=-5.0))
    pred = fmt.predict(path, currents, PredictOptions(rate=50.0))
    assert pred.status == "rows simulated in file order at 50 Hz"
    d = sweep_direction(x)
    sup = hj.Supply(2e7, 0.0)
    np.testing.assert_allclose(pred.predicted["Q_S"][0],
                               model.internal_leakage(x, d, sup, 0.02), rtol=1e-12)
    # the rate matters: at a tenth of it the same rows are swept ten times slower
    slow = fmt.predict(path, currents, PredictOptions(rate=5.0)).predicted["Q_S"][0]
    assert np.max(np.abs(slow - pred.predicted["Q_S"][0])) > 0.01 * np.max(slow)
    # written with the diagnosed files' rate, the model file supplies it
    write_valve_model(path, model, 2e7, 0.025, ["port_capacitance"], 50.0)
    np.testing.assert_array_equal(fmt.predict(path, currents, PredictOptions()).predicted[
        "Q_S"][0], pred.predicted["Q_S"][0])
