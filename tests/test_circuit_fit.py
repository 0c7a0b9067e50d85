"""`hydrajax fit` with ``kind = "circuit"``: a circuit file's values fitted to a
record written by the independent scipy model of ``independent_circuit.py``
(which shares no code with hydrajax), and the configuration's errors."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import independent_circuit as ic
from hydrajax.faces.cli import main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "sweeps" / "fit_supply_circuit.toml"
RECORD = ROOT / "sweeps" / "data" / "supply_rig_record.csv"


def test_the_shipped_record_is_the_independent_models():
    """sweeps/data/supply_rig_record.csv is ``independent_circuit.record()``, as written.

    The pressures agree to 1e-4 of the record's noise σ: LSODA at rtol 1e-10
    takes slightly different steps on different machines (measured: up to
    2.3e-6 bar, 1e-5 σ, against the file), so a relative 1e-8 would test the
    platform, not the file."""
    t, p_s, p_l = ic.record()
    got = np.loadtxt(RECORD, delimiter=",", skiprows=1)
    sigma_bar = ic.RECORD["sigma"] / 1e5
    np.testing.assert_allclose(got[:, 0], t, rtol=1e-9)
    np.testing.assert_allclose(got[:, 1], p_s, rtol=0, atol=1e-4 * sigma_bar)
    np.testing.assert_allclose(got[:, 2], p_l, rtol=0, atol=1e-4 * sigma_bar)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    out = tmp_path_factory.mktemp("fit_circuit")
    assert main(["fit", str(CONFIG), "--out", str(out), "--data", str(RECORD)]) == 0
    return out


def test_fit_recovers_the_independent_rigs_relief_gradient_and_precharge(fitted):
    """From starts 30 % off, the relief valve's gradient and the accumulator's
    precharge land within three standard errors of the values the independent
    model was run with, and the misfit of each channel is its noise level
    (σ = 0.2 bar): the fitted circuit explains the record down to the noise."""
    m = tomllib.loads((fitted / "model.toml").read_text())
    assert m["format"] == "hydrajax.fitted_circuit.v1" and m["converged"] is True
    truth = {"elements.relief.flow_gradient": ic.P["gradient"],
             "elements.acc.precharge_pressure": ic.P["precharge"]}
    for path, value in truth.items():
        p = m["parameters"][path]
        assert 0 < p["standard_error"] < 0.02 * value
        assert abs(p["value"] - value) < 3 * p["standard_error"], (path, p)
        assert p["identifiable"] and not p["at_bound"]
    sigma = ic.RECORD["sigma"]
    n = ic.RECORD["samples"]
    for name in ("S.P", "L.P"):
        # rms of n unit-variance residuals (less two fitted parameters): within ±4 σ/√(2n)
        assert abs(m["channels"][name]["rms"] / sigma - 1) < 4 / np.sqrt(2 * n)
        assert m["channels"][name]["rms_at_start"] > 10 * sigma
    assert m["data"]["rows"] == n and len(m["data"]["sha256"]) == 64


def test_summary_json_holds_the_model_file_numbers_and_the_figure_is_written(fitted):
    s = json.loads((fitted / "summary.json").read_text())
    m = tomllib.loads((fitted / "model.toml").read_text())
    for path, p in m["parameters"].items():
        assert s["parameters"][path]["value"] == p["value"]
    corr = np.asarray(s["correlation"])
    assert corr.shape == (2, 2) and np.allclose(np.diag(corr), 1.0)
    assert (fitted / "figures" / "circuit_fit.png").stat().st_size > 0


def test_predict_reproduces_the_fitted_misfit_from_the_model_file(fitted, tmp_path, capsys):
    """``hydrajax predict`` of the model file on the record it was fitted to: the
    input columns kept, one predicted column per fitted channel, whose rms
    distance to the measured column (in bar) is the fit's misfit."""
    out = tmp_path / "pred.csv"
    assert main(["predict", str(fitted / "model.toml"), "--input", str(RECORD),
                 "--out", str(out)]) == 0
    assert "SUCCESS" in capsys.readouterr().out
    m = tomllib.loads((fitted / "model.toml").read_text())
    with open(out) as f:
        header = f.readline().strip().split(",")
    assert header == ["t", "P_S", "P_L", "S.P_predicted [Pa]", "L.P_predicted [Pa]"]
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    for measured, predicted, name in ((1, 3, "S.P"), (2, 4, "L.P")):
        rms = np.sqrt(np.mean((table[:, predicted] - 1e5 * table[:, measured]) ** 2))
        assert rms == pytest.approx(m["channels"][name]["rms"], rel=1e-6), name
    assert main(["predict", str(fitted / "model.toml"), "--input", str(RECORD),
                 "--out", str(out), "--column", "time"]) == 2
    assert "no time column 'time'" in capsys.readouterr().err


@pytest.mark.parametrize("edit, shown", [
    (('path = "elements.relief.flow_gradient"', 'path = "elements.relief.gradient"'),
     "parameters[0].path: 'elements.relief.gradient' is not a parameter of supply_rig.toml; "
     "expected one of: circuit.rated_pressure"),
    (('output = "S.P"', 'output = "S.pressure"'),
     "channels[0].output: 'S.pressure' is not a state or output of the circuit; expected one "
     "of: S, L"),
    (('unit = "bar"\nsigma = "0.2 bar"\n\n[[channels]]\noutput = "L.P"',
      'unit = "mm"\nsigma = "0.2 bar"\n\n[[channels]]\noutput = "L.P"'),
     "channels[0].unit: unit = 'mm'; expected a unit convertible to Pa"),
    (('column = "P_L"', 'column = "P_load"'),
     "channels[1].column: no column 'P_load' in"),
    (('start = "35 bar"', 'start = "95 bar"'),
     "parameters.elements.acc.precharge_pressure: start = 9.5e+06 Pa must lie strictly "
     "between lower = 1000000.0 and upper = 9000000.0 Pa"),
    (('lower = "10 bar"', 'lower = "10 m"'),
     "parameters[1].lower: expected a quantity convertible to Pa"),
])
def test_configuration_errors_name_the_key_and_what_was_expected(tmp_path, capsys, edit, shown):
    text = CONFIG.read_text()
    assert edit[0] in text
    bad = tmp_path / "sweeps" / "bad.toml"
    bad.parent.mkdir()
    (tmp_path / "sweeps" / "circuits").mkdir()
    (tmp_path / "sweeps" / "circuits" / "supply_rig.toml").write_text(
        (ROOT / "sweeps" / "circuits" / "supply_rig.toml").read_text())
    bad.write_text(text.replace(*edit))
    assert main(["fit", str(bad), "--out", str(tmp_path / "o"), "--data", str(RECORD)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: {shown}" in err, err
    assert not (tmp_path / "o").exists()


def test_a_non_increasing_time_column_is_refused_naming_the_line(tmp_path, capsys):
    rows = RECORD.read_text().splitlines()
    rows[5], rows[6] = rows[6], rows[5]
    swapped = tmp_path / "swapped.csv"
    swapped.write_text("\n".join(rows) + "\n")
    assert main(["fit", str(CONFIG), "--out", str(tmp_path / "o"), "--data", str(swapped)]) == 2
    assert f"{swapped}, line 7, column 't': t = 0.125 s after 0.15 s; the time must increase" \
        in capsys.readouterr().err
