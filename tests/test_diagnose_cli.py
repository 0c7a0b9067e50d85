"""`hydrajax diagnose`: bad input is refused naming file, column or key, and problem."""

import dataclasses
import json

import numpy as np
import pytest

from hidden_effects import RIG, RIG_TOML as NOMINAL_RIG_TOML
from hydrajax.faces.cli import main
from hydrajax.io import ConfigError, DataError
from hydrajax.workflows.diagnosis import generate, write_time_series
from hydrajax.workflows.diagnosis.data import read_rig, read_time_series

RIG_TOML = NOMINAL_RIG_TOML + """[fit]
parameters = ["valve.alpha", "cylinder.beta", "load.b"]
"""


def _csv(path, n=100, header="t,xv,xp,P1,P2", t=None, p=5e6, bad=None):
    t = np.arange(n) * 1e-3 if t is None else t
    rows = [header]
    for i, ti in enumerate(t):
        vals = [repr(float(ti)), "1e-5", "0.0", repr(p), repr(p)]
        if bad is not None and i == bad[0]:
            vals[bad[1]] = bad[2]
        rows.append(",".join(vals))
    path.write_text("\n".join(rows) + "\n")
    return path


def test_reads_good_file_and_rig(tmp_path):
    d = read_time_series(_csv(tmp_path / "a.csv"), RIG)
    assert d.t.size == 100
    rig = read_rig(_write(tmp_path / "rig.toml", RIG_TOML))
    assert rig.fit == ("valve.alpha", "cylinder.beta", "load.b") and rig.PS == 1e7


def _write(p, s):
    p.write_text(s)
    return p


@pytest.mark.parametrize("kwargs, match", [
    # any non-empty subset of xp, P1, P2, Q, F makes a record (tests/test_diagnose_channels.py,
    # tests/test_diagnose_flow_force.py)
    (dict(header="t,xv,x_p,P_1,P_2"),
     r"has none of the measured channels \['xp', 'P1', 'P2', 'Q', 'F'\]"),
    (dict(header="t,xv,i,P1,P2"), r"has both of the command columns \['xv', 'i'\]"),
    (dict(t=np.r_[np.arange(60) * 1e-3, 0.01, np.arange(61, 100) * 1e-3]), "non-monotone"),
    (dict(t=np.r_[np.arange(60) * 1e-3, 59 * 1e-3, np.arange(61, 100) * 1e-3]), "duplicated"),
    (dict(bad=(5, 3, "nan")), r"line 7, column 'P1'.*not a finite"),
    (dict(bad=(5, 2, "abc")), r"line 7, column 'xp': cannot read 'abc'"),
    (dict(p=50.0), r"column 'P1'.*look like bar"),
    (dict(n=20), r"only 20 data rows"),
])
def test_bad_time_series_refused(tmp_path, kwargs, match):
    f = _csv(tmp_path / "bad.csv", **kwargs)
    with pytest.raises(DataError, match=match) as e:
        read_time_series(f, RIG)
    assert str(f) in str(e.value)


@pytest.mark.parametrize("bad, match", [
    # one glitched position, 1000 m on a 0.2 m stroke
    ((5, 2, "1000"), r"line 7, column 'xp': 1000.0 m is outside what the rig can produce, "
                     r"expected \|xp\| <= S/2 \+ 0.05 S = 0.11 m \(stroke S = 0.2 m\)"),
    # below vacuum, whether the record is absolute or gauge
    ((9, 3, "-2e5"), r"line 11, column 'P1': -200000.0 Pa is outside .* -101325 Pa \(vacuum\)"),
    # three times the 10 MPa supply
    ((0, 4, "3e7"), r"line 2, column 'P2': 30000000.0 Pa is outside .* <= 2 P_S = 2e\+07 Pa"),
])
def test_values_no_rig_can_produce_are_refused_with_the_row(tmp_path, bad, match):
    f = _csv(tmp_path / "glitch.csv", bad=bad)
    with pytest.raises(DataError, match=match):
        read_time_series(f, RIG)
    read_time_series(f)  # without a rig the reader cannot know the range


def test_every_out_of_range_row_is_counted(tmp_path):
    f = _csv(tmp_path / "clipped.csv", p=-3e5)
    with pytest.raises(DataError, match=r"line 2, column 'P1': .* \(100 rows in all\)"):
        read_time_series(f, RIG)


def test_glitched_record_is_refused_by_the_command(tmp_path, capsys):
    rig = _write(tmp_path / "rig.toml", RIG_TOML)
    f = _csv(tmp_path / "glitch.csv", bad=(5, 2, "1000"))
    assert main(["diagnose", str(f), "--rig", str(rig), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "line 7, column 'xp': 1000.0 m is outside what the rig can produce" in err
    assert not (tmp_path / "out").exists()


def test_bad_rig_refused(tmp_path):
    f = _write(tmp_path / "rig.toml", RIG_TOML.replace("beta = 1e9", ""))
    with pytest.raises(ConfigError, match=r"rig.toml: cylinder\.beta: required key missing"):
        read_rig(f)
    f = _write(tmp_path / "rig2.toml", RIG_TOML.replace('"load.b"]', '"load.c"]'))
    with pytest.raises(ConfigError, match=r"rig2.toml: fit\.parameters: unknown parameter 'load.c'"):
        read_rig(f)
    f = _write(tmp_path / "rig3.toml", RIG_TOML.replace("PR = 0.0", "PR = 2e7"))
    with pytest.raises(ConfigError, match=r"rig3.toml: supply: PR = 2e\+07 Pa must be < PS"):
        read_rig(f)


def test_rig_quantities_with_units(tmp_path):
    # the nominal rig, every quantity given in other units: the same Rig
    text = (NOMINAL_RIG_TOML.replace("PS = 1e7", 'PS = "100 bar"')
            .replace("L = 1e-3", 'L = "1 mm"').replace("A1 = 5e-4", 'A1 = "5 cm^2"')
            .replace("V10 = 7e-5", 'V10 = "70 cm^3"').replace("beta = 1e9", 'beta = "1 GPa"')
            .replace("b = 2000.0", 'b = "2 kN s/m"'))
    rig = read_rig(_write(tmp_path / "rig.toml", text))
    for f in dataclasses.fields(RIG):
        if f.name not in ("fit", "command_between_samples", "rated_current"):
            assert getattr(rig, f.name) == pytest.approx(getattr(RIG, f.name), rel=1e-12), f.name
    assert rig.fit == RIG.fit
    assert rig.rated_current is None
    with_current = text.replace('L = "1 mm"', 'L = "1 mm"\nrated_current = "10 mA"')
    assert read_rig(_write(tmp_path / "i.toml", with_current)).rated_current == pytest.approx(0.01)
    assert rig.command_between_samples == RIG.command_between_samples == "spline"
    assert read_rig(_write(tmp_path / "o.toml", NOMINAL_RIG_TOML + """[options]
friction_velocity = "5 mm/s"
""")).friction_velocity == pytest.approx(5e-3, rel=1e-12)
    assert read_rig(_write(tmp_path / "l.toml", NOMINAL_RIG_TOML + """[options]
command_between_samples = "linear"
""")).command_between_samples == "linear"


@pytest.mark.parametrize("old, new, match", [
    ('L = 1e-3', 'L = "1 kg"', r"valve\.L: expected a quantity convertible to m \(got '1 kg'"),
    ('PS = 1e7', 'PS = "100 furlongs"', r"supply\.PS: expected a quantity convertible to Pa"),
    ('beta = 1e9', 'beta = 1e9\nbetta = 2e9', r"cylinder\.betta: unknown key; expected one of: "
                                               r"A1, A2, V10, V20, beta, stroke"),
    ('[load]', '[loads]', r"loads: unknown key"),
    ('m = 20.0', 'm = -20.0', r"load\.m: expected > 0 kg \(got -20.0\)"),
    ('k = 0.0', 'k = 0.0\n[options]\ncommand_between_samples = "cubic"',
     r"options\.command_between_samples: Input should be 'spline' or 'linear' \(got 'cubic'\)"),
])
def test_bad_rig_quantity_or_key_names_file_and_key(tmp_path, old, new, match):
    f = _write(tmp_path / "rig.toml", NOMINAL_RIG_TOML.replace(old, new))
    with pytest.raises(ConfigError, match=match) as e:
        read_rig(f)
    assert str(e.value).startswith(f"{f}: ")


def test_cli_exit_code_and_message(tmp_path, capsys):
    f = _csv(tmp_path / "bad.csv", header="t,xv,x_p,P_1,P_2")
    rig = _write(tmp_path / "rig.toml", RIG_TOML)
    assert main(["diagnose", str(f), "--rig", str(rig), "--out", str(tmp_path / "o")]) == 2
    assert "none of the measured channels" in capsys.readouterr().err
    assert main(["diagnose", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "needs --rig" in capsys.readouterr().err
    assert main(["diagnose", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "missing bench file" in capsys.readouterr().err
    assert main(["diagnose", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 2
    assert f"{tmp_path / 'none'}: no such file or folder" in capsys.readouterr().err
    assert main(["diagnose", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--supply-pressure", "3 kg"]) == 2
    assert "--supply-pressure '3 kg': expected a quantity convertible to Pa" in (
        capsys.readouterr().err)


def test_bad_options_refused(tmp_path, capsys):
    f = _csv(tmp_path / "a.csv")
    rig = _write(tmp_path / "rig.toml", RIG_TOML)
    assert main(["diagnose", str(f), "--rig", str(rig), "--out", str(tmp_path / "o"),
                 "--substeps", "0"]) == 2
    assert "--substeps 0: expected an integer >= 1" in capsys.readouterr().err
    valve = _write(tmp_path / "model.toml", 'format = "hydrajax.fitted_valve.v1"\n')
    assert main(["predict", str(valve), "--input", str(f), "--out", str(tmp_path / "p.csv"),
                 "--initial-state", "model"]) == 2
    assert "model.toml: --initial-state model does not apply to a fitted servovalve model" in (
        capsys.readouterr().err)


def test_dropouts_are_refused_by_default_and_skipped_when_asked(tmp_path):
    """Empty and NaN cells (a logger's dropouts) and an all-empty row: refused naming the
    line; with drop_bad_rows the other rows are kept, in order, and the lines listed."""
    f = _csv(tmp_path / "dropouts.csv", n=60)
    lines = f.read_text().splitlines()
    lines[6] = lines[6].replace("1e-5", "", 1)        # empty xv on file line 7
    lines[11] = lines[11].rsplit(",", 1)[0] + ",nan"  # NaN P2 on line 12
    lines[20] = ",,,,"                                 # every cell empty on line 21
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=r"line 7, column 'xv': cannot read ''"):
        read_time_series(f, RIG)
    d = read_time_series(f, RIG, drop_bad_rows=True)
    assert d.dropped_lines == (7, 12, 21)
    kept = [k for k in range(60) if k + 2 not in (7, 12, 21)]
    np.testing.assert_array_equal(d.t, np.arange(60)[kept] * 1e-3)


@pytest.mark.parametrize("flag", ["--drop-bad-rows", "--robust"])
def test_record_options_do_not_apply_to_a_bench_folder(tmp_path, capsys, flag):
    folder = tmp_path / "bench"
    folder.mkdir()
    assert main(["diagnose", str(folder), "--out", str(tmp_path / "o"), flag]) == 2
    assert f"{flag} applies to a time-series record" in capsys.readouterr().err


@pytest.mark.expensive
def test_diagnosis_with_dropouts_skipped_still_names_the_hidden_overlap(tmp_path, capsys):
    """The README's 30 µm overlap record with three dropout cells: refused as it stands,
    diagnosed with --drop-bad-rows (same effect, lap within 3 µm), rows listed."""
    rig = _write(tmp_path / "rig.toml", NOMINAL_RIG_TOML)
    record = generate(read_rig(rig), "multisine", {"valve_lap": {"lap": -3e-5}}, seed=0,
                      duration=0.8, rate=250.0)
    f = tmp_path / "record.csv"
    write_time_series(f, record)
    lines = f.read_text().splitlines()
    for k, column in ((30, 2), (90, 3), (150, 4)):
        cells = lines[k].split(",")
        cells[column] = "nan" if column != 3 else ""
        lines[k] = ",".join(cells)
    f.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    args = ["diagnose", str(f), "--rig", str(rig), "--out", str(out),
            "--effects", "valve_lap,valve_leakage"]
    assert main(args) == 2
    assert main(args + ["--drop-bad-rows"]) == 0
    assert "dropped 3 rows with empty or non-finite cells (lines 31, 91, 151)" in capsys.readouterr().out
    rep = json.loads((out / "diagnosis.json").read_text())
    assert rep["effect"] == "valve_lap"
    assert rep["dropped_rows"] == {"count": 3, "lines": [31, 91, 151]}
    assert rep["parameters"]["valve_lap.lap"]["value"] == pytest.approx(-3e-5, abs=3e-6)


def _bench_folder(folder, extra=()):
    folder.mkdir()
    quantity = {"leakage_full_range.txt": "Flow (GPM)", "pressure_gain.txt": "Pressure (psi)",
                "flow_gain.txt": "Flow (GPM)"}
    for name in list(quantity) + list(extra):
        rows = "".join(f"{i}m\t0.2\n" for i in range(-5, 6))
        (folder / name).write_text(f"Current (mA) - Plot 0\t{quantity.get(name, 'Flow (GPM)')}"
                                   f" - Plot 0\n{rows}")
    return folder


def test_bench_rate_and_holdout_options_refused(tmp_path, capsys):
    folder = _bench_folder(tmp_path / "bench", ["leakage_pm5mA_period20.txt"])
    out = str(tmp_path / "o")
    assert main(["diagnose", str(folder), "--out", out, "--rate", "0 Hz"]) == 2
    assert "rate 0.0: expected rows per second > 0 [Hz]" in capsys.readouterr().err
    assert main(["diagnose", str(folder), "--out", out, "--rate", "3 m"]) == 2
    assert "--rate '3 m': expected a quantity convertible to Hz" in capsys.readouterr().err
    assert main(["diagnose", str(folder), "--out", out, "--holdout-curve", "period7"]) == 2
    err = capsys.readouterr().err
    assert "holdout curve 'period7': not among the curves" in err
    assert "'leakage_pm5mA_period20'" in err


def test_bench_folder_reads_every_sweep():
    from hydrajax.workflows.diagnosis.static import read_bench_folder
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        folder = _bench_folder(Path(d) / "bench", ["leakage_pm5mA_period20.txt",
                                                   "notes.txt"])
        (folder / "leakage_pm5mA_period200.txt").write_text(
            "Current (mA) - Plot 0\tFlow (GPM) - Plot 0\n" + "1m\t0.2\n" * 30)
        read = read_bench_folder(folder)
        assert sorted(read) == ["flow_gain", "leakage", "leakage_pm5mA_period20",
                                "leakage_pm5mA_period200", "pressure_gain"]
        assert read["leakage_pm5mA_period200"].x.size == 30
