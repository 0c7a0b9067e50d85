"""Records that measure the flow ``Q`` in the line from the valve's A port into
chamber 1, or the rod force ``F`` (a load cell between rod and load), beside or
instead of x_p, P_1, P_2.

Expected values come from the independent simulator (``independent_rig``, plain
scipy): its own q_1 = α[√(P_S − P_1) a_s − √(P_1 − P_R) a_r] and
A_1 P_1 − A_2 P_2 − μ tanh(v/v_s) at its states, and its parameters for the
fitted ones; the unit conversions from their definitions (1 L/min = 1e-3/60 m³/s)."""

import scipy.io
import numpy as np
import pytest

import independent_rig as ir

from hidden_effects import RIG, RIG_TOML
from hydrajax._checks import ParameterError
from hydrajax.io.errors import DataError
from hydrajax.io.model_files import PredictOptions
from hydrajax.io.schema import ConfigError
from hydrajax.workflows.diagnosis import TimeSeries, diagnose_record_file, read_time_series
from hydrajax.workflows.diagnosis.data import read_rig_file
from hydrajax.workflows.diagnosis.generator import truth_plant
from hydrajax.workflows.diagnosis.model_files import predict_rig, write_rig_model
from hydrajax.workflows.diagnosis.records import DEFAULT_SIGMA, time_series_channel

MULTISINE = dict(duration=0.8, rate=250.0)
FRICTION = {"coulomb_friction": ir.NOMINAL["coulomb_friction"]}
#: the simulator holds the command linear between samples: so does the model here
LINEAR = '[options]\ncommand_between_samples = "linear"\n'


def _write(path, rec, columns):
    cols = np.column_stack([rec[c] for c in columns])
    np.savetxt(path, cols, delimiter=",", header=",".join(columns), comments="", fmt="%.12g")
    return path


def test_plant_flow_and_force_are_the_independent_simulators():
    # the channel's Q and F columns at the true parameters against the simulator's
    # own flow and force at its states (noise-free): far inside the noise
    t, u, y = ir.simulate_states("multisine", FRICTION, **MULTISINE)
    q, f = ir.flow_and_force(u, y, FRICTION)
    data = TimeSeries(t, u, y[:, 0], y[:, 2], y[:, 3], Q=q, F=f)
    assert data.channels == ("x_p", "P_1", "P_2", "Q", "F")
    assert data.channel_units == ("m", "Pa", "Pa", "m^3/s", "N")
    channel, _ = time_series_channel(data, 8)
    pred = np.asarray(channel.predict(truth_plant(RIG, data.command("linear"), FRICTION)))
    for k, name in enumerate(data.channels):
        err = np.max(np.abs(pred[: t.size, k] - data.observed[:, k])) / ir.NOISE[name]
        assert err < 0.05, (name, err)
    # (and the signals are far above their noise, so the comparison says something)
    assert np.max(np.abs(q)) > 10 * ir.NOISE["Q"] and np.max(np.abs(f)) > 10 * ir.NOISE["F"]


def test_a_record_without_flow_or_force_has_three_channels():
    t = np.arange(60) / 250.0
    data = TimeSeries(t, 0 * t, 0 * t, None, None)
    assert data.channels == ("x_p", "P_1", "P_2") and data.measured == ("xp",)
    assert data.valid().shape == (60, 3) and data.Q is None


def test_a_measured_channel_without_a_noise_level_is_named():
    t = np.arange(60) / 250.0
    data = TimeSeries(t, 0 * t, 0 * t, None, None, F=0 * t)
    sigma = {k: DEFAULT_SIGMA[k] for k in ("x_p", "P_1", "P_2")}
    with pytest.raises(ParameterError, match=r"no noise level for the measured channels \['F'\]"):
        time_series_channel(data, 8, sigma)


@pytest.fixture(scope="module")
def friction_without_pressures(tmp_path_factory):
    """The diagnosis of a hidden Coulomb friction from x_p, Q and F (no pressure)."""
    folder = tmp_path_factory.mktemp("flow_force")
    (rec,) = ir.records("multisine", FRICTION, (0,), flow_and_force_too=True, **MULTISINE)
    rig = folder / "rig.toml"
    rig.write_text(RIG_TOML + LINEAR)
    csv = _write(folder / "xp_Q_F.csv", rec, ("t", "xv", "xp", "Q", "F"))
    return rec, rig, csv, diagnose_record_file(csv, rig, effects=["coulomb_friction"])


def test_position_flow_and_force_without_pressures_name_the_friction(
        friction_without_pressures):
    rec, _, _, rep = friction_without_pressures
    assert rep["measured"] == ["xp", "Q", "F"]
    assert rep["channel"].name == "x_p,P_1,P_2,Q,F"
    assert rep["effect"] == "coulomb_friction" and rep["effects"] == ["coulomb_friction"]
    # the model ends at the noise floor of the channels given
    assert rep["gap_after"] <= rep["noise_floor_gap"] < rep["gap_before"]
    est = rep["parameters"]["coulomb_friction.mu"]
    assert abs(est["value"] - 200.0) < 4 * est["standard_error"]
    # the calibration within its standard errors of the simulator's values, and
    # identified from these channels alone (the flow carries α, the force β's
    # pressure build-up and the load's damping)
    for name, truth in (("valve.alpha", ir.RIG["alpha"]), ("cylinder.beta", ir.RIG["beta"]),
                        ("load.b", ir.RIG["b"])):
        got = rep["identifiability"][name]
        assert got["verdict"] == "identified", (name, got)
        assert abs(got["value"] - truth) < 4 * got["standard_error"], (name, got, truth)


def test_the_diagnosed_model_predicts_the_flow_and_force(friction_without_pressures, tmp_path):
    # written and read back, the final model predicts the measured Q and F at the
    # noise level from its fitted initial state
    rec, _, csv, rep = friction_without_pressures
    model = tmp_path / "model.toml"
    write_rig_model(model, rep["rig"], rep["models"]["final"], rep["effects"], rep["command"])
    pred = predict_rig(model, csv, PredictOptions(initial_state="model"))
    assert set(pred.predicted) == {"x_p", "P_1", "P_2", "Q", "F"}
    for name, column in (("Q", "Q"), ("F", "F"), ("x_p", "xp")):
        z = (pred.predicted[name][0] - rec[column]) / ir.NOISE[name]
        assert np.sqrt(np.mean(z ** 2)) < 1.5, name


def test_flow_and_force_beyond_what_the_rig_can_produce_are_refused(tmp_path):
    # 2 α L √(P_S − P_R) = 1.26e-4 m³/s and 2 P_S max(A_1, A_2) = 1e4 N for the test rig
    (rec,) = ir.records("multisine", {}, (0,), flow_and_force_too=True, **MULTISINE)
    rig = read_rig_file(_rig(tmp_path)).rig()
    for column, value, limit in (("Q", 2e-4, r"0\.0001265 m\^3/s"),
                                 ("F", -2e4, r"1e\+04 N")):
        bad = {k: v.copy() for k, v in rec.items()}
        bad[column][17] = value
        csv = _write(tmp_path / f"{column}.csv", bad, ("t", "xv", "xp", column))
        with pytest.raises(DataError, match=rf"{column}\.csv, line 19, column '{column}': "
                                            rf"{value!r} .*expected \|{column}\| <= .*{limit}"):
            read_time_series(csv, rig)


def _rig(tmp_path, extra=""):
    path = tmp_path / "rig.toml"
    path.write_text(RIG_TOML + extra)
    return path


def test_noise_table_sets_each_channels_weight(tmp_path):
    f = read_rig_file(_rig(tmp_path, '[noise]\nQ = "0.1 L/min"\nF = "0.02 kN"\n'))
    sigma = f.noise.sigma()
    assert sigma["Q"] == pytest.approx(0.1e-3 / 60, rel=1e-12)
    assert sigma["F"] == pytest.approx(20.0, rel=1e-12)
    assert sigma["x_p"] == DEFAULT_SIGMA["x_p"] and sigma["P_1"] == DEFAULT_SIGMA["P_1"]
    with pytest.raises(ConfigError, match=r"noise\.Q"):
        read_rig_file(_rig(tmp_path, '[noise]\nQ = "3 bar"\n'))
    with pytest.raises(ConfigError, match=r"noise\.F"):
        read_rig_file(_rig(tmp_path, "[noise]\nF = -1.0\n"))


def test_a_logger_file_maps_flow_and_force_with_units(tmp_path):
    # a .mat record logging the flow in L/min and the force in kN
    (rec,) = ir.records("multisine", {}, (0,), flow_and_force_too=True, **MULTISINE)
    mat = tmp_path / "record.mat"
    scipy.io.savemat(mat, {"time": rec["t"].reshape(-1, 1), "spool": rec["xv"].reshape(-1, 1),
                           "flow_lpm": (rec["Q"] * 60e3).reshape(-1, 1),
                           "load_kN": (rec["F"] * 1e-3).reshape(-1, 1)})
    f = read_rig_file(_rig(tmp_path, '[channels]\nt = { name = "time" }\n'
                                     'xv = { name = "spool" }\n'
                                     'Q = { name = "flow_lpm", unit = "L/min" }\n'
                                     'F = { name = "load_kN", unit = "kN" }\n'))
    got = read_time_series(mat, f.rig(), channels=f.channels)
    assert got.measured == ("Q", "F")
    np.testing.assert_allclose(got.Q, rec["Q"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(got.F, rec["F"], rtol=1e-12, atol=0)
    with pytest.raises(ConfigError, match=r"unit = 'kN': expected a unit of volume flow"):
        read_rig_file(_rig(tmp_path, '[channels]\nt = { name = "time" }\n'
                                     'xv = { name = "spool" }\n'
                                     'Q = { name = "flow_lpm", unit = "kN" }\n'))
