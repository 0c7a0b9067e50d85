"""Records with some of the channels: any non-empty subset of xp, P1, P2, and the
command as spool position ``xv`` or as valve current ``i``.

The records come from the independent simulator (``independent_rig``, plain
scipy); a channel left out is a column left out of the CSV. Expected values:
the simulator's parameters; for a current record the true spool position per
ampere K = x_v / i written into the record; and, for the standard errors, that
leaving data out can only lose information (at the same parameters the Fisher
information of a subset is at most that of the whole record, so no standard
error shrinks — up to the small move of the fitted point)."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import independent_rig as ir

from hidden_effects import RIG_TOML
from hydrajax.io.errors import DataError
from hydrajax.io.schema import ConfigError
from hydrajax.workflows.diagnosis import diagnose_record_file, read_time_series
from hydrajax.workflows.diagnosis.workflow import identifiability
from hydrajax.workflows.fitting import Channel, FitParameter, FitSettings, fit

MULTISINE = ("multisine", 0.8, 250.0)
RATED_CURRENT = 0.01  # [A] in the rig file
#: The record's true spool position per ampere: 10 % above the rig file's L/i_rated.
TRUE_GAIN = 1.1 * ir.RIG["L"] / RATED_CURRENT
CALIBRATED = ("valve.alpha", "cylinder.beta", "load.b")


def _write(path, rec, columns):
    cols = np.column_stack([rec[c] for c in columns])
    np.savetxt(path, cols, delimiter=",", header=",".join(columns), comments="", fmt="%.12g")
    return path


@pytest.fixture(scope="module")
def record():
    kind, duration, rate = MULTISINE
    (rec,) = ir.records(kind, {}, (0,), duration=duration, rate=rate)
    rec["i"] = rec["xv"] / TRUE_GAIN
    return rec


@pytest.fixture(scope="module")
def rig_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rig") / "rig.toml"
    # the simulator holds the command linear between samples: so does the model here
    # (with the default spline, the interpolation misfit moves b by 5 standard
    # errors on the x_p-only record, which has no pressure to pin the damping)
    path.write_text(RIG_TOML.replace("L = 1e-3", f"L = 1e-3\nrated_current = {RATED_CURRENT}")
                    + '[options]\ncommand_between_samples = "linear"\n')
    return path


@pytest.fixture(scope="module")
def reports(record, rig_file, tmp_path_factory):
    """Diagnosis reports (clean record) per measured subset, and of the current record."""
    folder = tmp_path_factory.mktemp("records")
    out = {}
    for measured in (("xp", "P1", "P2"), ("xp",), ("P1", "P2")):
        csv = _write(folder / f"{'_'.join(measured)}.csv", record, ("t", "xv") + measured)
        out[measured] = diagnose_record_file(csv, rig_file, effects=["coulomb_friction"])
    csv = _write(folder / "current.csv", record, ("t", "i", "xp", "P1", "P2"))
    out["current"] = diagnose_record_file(csv, rig_file, effects=["coulomb_friction"])
    return out


@pytest.mark.parametrize("measured", [("xp",), ("P1", "P2")],
                         ids=lambda m: "+".join(m))
def test_a_subset_calibrates_within_its_standard_errors(reports, measured):
    rep, full = reports[measured], reports[("xp", "P1", "P2")]
    assert rep["measured"] == list(measured)
    # a clean record: the baseline is at the noise floor of the channels given
    assert rep["effect"] == "none", (rep["effect"], rep["gap_before"], rep["noise_floor_gap"])
    truth = {"valve.alpha": ir.RIG["alpha"], "cylinder.beta": ir.RIG["beta"],
             "load.b": ir.RIG["b"]}
    for name in CALIBRATED:
        got, ref = rep["identifiability"][name], full["identifiability"][name]
        assert got["standard_error"] >= 0.9 * ref["standard_error"], (name, got, ref)
        if got["verdict"] != "not identified":
            assert abs(got["value"] - truth[name]) < 5 * got["standard_error"] + 0.01 * truth[name]
    # the channels not measured have no held-out gap
    left_out = {"xp": "x_p", "P1": "P_1", "P2": "P_2"}
    for c, name in left_out.items():
        assert (name in rep["channel_gap_before"] and
                np.isfinite(rep["channel_gap_before"][name])) == (c in measured)


def test_full_record_identifies_every_calibration_parameter(reports):
    ident = reports[("xp", "P1", "P2")]["identifiability"]
    assert [ident[n]["verdict"] for n in CALIBRATED] == ["identified"] * 3


def test_current_record_calibrates_the_valve_gain(reports):
    rep = reports["current"]
    assert rep["command"] == "i"
    ident = rep["identifiability"]
    # a current record sets α K only: K is calibrated, α is held at the rig's value
    assert "valve.alpha" not in ident
    gain = ident["valve.current_gain"]
    assert gain["unit"] == "m/A" and gain["verdict"] == "identified"
    assert abs(gain["value"] - TRUE_GAIN) < 5 * gain["standard_error"] + 1e-3 * TRUE_GAIN
    assert rep["effect"] == "none", (rep["gap_before"], rep["noise_floor_gap"])


class _TwoParameters(eqx.Module):
    a: float
    b: float


def _product(m, xs):
    return m.a * m.b * xs


def _line(m, xs):
    return m.a + m.b * xs


@pytest.mark.parametrize("prediction, expected", [(_product, "not identified"),
                                                  (_line, "identified")],
                         ids=["a*b*x", "a+b*x"])
def test_identifiability_of_a_product_and_of_a_line(prediction, expected):
    # y = a b x determines only the product: neither factor is identified; y = a + b x
    # determines both (to 1e-3 noise on 50 points: relative errors about 1e-3)
    x = jnp.linspace(0.0, 1.0, 50)
    y = np.asarray(prediction(_TwoParameters(2.0, 3.0), x))
    y = y + np.random.default_rng(0).normal(0, 1e-3, x.size)
    params = [FitParameter("a", "a", 0.1, 10.0, "linear", "1", 1.0),
              FitParameter("b", "b", 0.1, 10.0, "linear", "1", 1.0)]
    res = fit(_TwoParameters(1.5, 2.5), params, [Channel("y", prediction, x, y, 1e-3)],
              FitSettings(rtol=1e-10, atol=1e-12, max_steps=200, covariance="sigma"))
    got = identifiability(res, ["a", "b"])
    assert [got[n]["verdict"] for n in ("a", "b")] == [expected] * 2, got
    assert got["a"]["most_correlated_with"] == "b"


def test_reader_accepts_subsets_and_refuses_non_records(tmp_path, record, rig_file):
    ok = _write(tmp_path / "p.csv", record, ("t", "i", "P2"))
    data = read_time_series(ok)
    assert data.measured == ("P2",) and data.command_column == "i"
    assert np.all(np.isnan(data.xp)) and not data.valid()[:, :2].any()
    for columns, problem in ((("t", "xv", "i", "xp"), "both of the command columns"),
                             (("t", "xp", "P1"), "neither of the command columns"),
                             (("t", "xv"), "none of the measured channels"),
                             (("xv", "xp"), "no time column")):
        bad = _write(tmp_path / "bad.csv", record, columns)
        with pytest.raises(DataError, match=problem) as e:
            read_time_series(bad)
        assert str(bad) in str(e.value) and "i [A] (valve current)" in str(e.value)


def test_current_record_needs_the_rated_current(tmp_path, record):
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_TOML)
    csv = _write(tmp_path / "i.csv", record, ("t", "i", "xp"))
    with pytest.raises(ValueError, match="valve.rated_current"):
        diagnose_record_file(csv, rig)
    rig.write_text(RIG_TOML.replace("L = 1e-3", "L = 1e-3\nrated_current = '10 bar'"))
    with pytest.raises(ConfigError, match="rated_current"):
        diagnose_record_file(csv, rig)


def test_unmeasured_segment_states_come_from_the_simulation():
    # a record of x_p only, cut into segments: the later segments' start
    # pressures (and velocities) come from the start plant's simulation; on a
    # noise-free record of the independent simulator, with the rig's true values
    # and the command linear between samples as there, they are its pressures
    import dataclasses

    from hidden_effects import RIG
    from hydrajax.workflows.diagnosis import TimeSeries
    from hydrajax.workflows.diagnosis.records import data_segment_states, segment_starts
    from hydrajax.workflows.diagnosis.time_series import plant_for

    t, u, xp, p1, p2 = ir.simulate("multisine", {}, duration=0.8, rate=250.0)
    data = TimeSeries(t, u, xp, None, None)
    rig = dataclasses.replace(RIG, command_between_samples="linear")
    plant = plant_for(rig, dataclasses.replace(data, P1=p1, P2=p2))  # start as the simulator
    starts = segment_starts(t.size, 50)
    got = data_segment_states(data, starts, plant)
    rows = starts[1:]
    assert np.array_equal(got[:, 0], xp[rows])  # measured: taken from the record
    np.testing.assert_allclose(got[:, 2], p1[rows], rtol=0, atol=1e-2 * ir.NOISE["P_1"])
    np.testing.assert_allclose(got[:, 3], p2[rows], rtol=0, atol=1e-2 * ir.NOISE["P_2"])
    with pytest.raises(ValueError, match="pass the plant"):
        data_segment_states(data, starts)


def test_current_model_predicts_its_record_and_refuses_a_spool_record(reports, record,
                                                                       tmp_path):
    # the diagnosed model of the current record, written and read back: from the
    # fitted initial state it reproduces the record's x_p at the noise level (the
    # diagnosis ended at the noise floor); a record commanded by xv is refused
    from hydrajax.io.model_files import PredictOptions
    from hydrajax.workflows.diagnosis.model_files import predict_rig, write_rig_model

    rep = reports["current"]
    model = tmp_path / "model.toml"
    write_rig_model(model, rep["rig"], rep["models"]["final"], rep["effects"], rep["command"])
    csv = _write(tmp_path / "i.csv", record, ("t", "i", "xp", "P1", "P2"))
    pred = predict_rig(model, csv, PredictOptions(initial_state="model"))
    x = pred.predicted["x_p"][0]
    z = (x - record["xp"]) / ir.NOISE["x_p"]
    assert np.sqrt(np.mean(z ** 2)) < 1.5
    spool = _write(tmp_path / "xv.csv", record, ("t", "xv", "xp"))
    with pytest.raises(ConfigError, match=r"model.command = 'i'.*has 'xv'"):
        predict_rig(model, spool, PredictOptions())


def test_channel_table_of_a_logger_record_with_some_channels():
    # [channels] of a .mat/HDF5/TDMS record: a current command and one pressure is a
    # record; the current's unit must be a current; both commands are refused
    from hydrajax.workflows.diagnosis.data import ChannelsTable

    table = ChannelsTable(i={"name": "coil", "unit": "mA"}, P2={"name": "pB", "unit": "bar"})
    wanted = table.wanted()
    assert sorted(wanted) == ["P2", "i"]
    assert wanted["i"].unit == "mA"
    for bad, problem in (({"i": {"name": "coil", "unit": "bar"}, "xp": {"name": "x"}},
                          r"unit = 'bar': expected a unit of current \(convertible to A\)"),
                         ({"xv": {"name": "s"}, "i": {"name": "coil"}, "xp": {"name": "x"}},
                          "both of the command columns"),
                         ({"i": {"name": "coil"}}, "none of the measured channels")):
        with pytest.raises(ValueError, match=problem):
            ChannelsTable(**bad)
