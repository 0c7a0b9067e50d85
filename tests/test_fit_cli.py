"""`hydrajax fit` and `hydrajax predict` end to end on bench files written by the
test from a known valve (never the real data), and the command line itself."""

import csv
import dataclasses
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax import LeakyServovalve, Supply
from hydrajax.faces.cli import COMMANDS, build_parser, main
from hydrajax.workflows.fitting import ValveTestModel
from hydrajax.workflows.fitting.servovalve_bench import VALVE_FIELDS, read_model_file

PSI = 6894.757293168361
GPM = 3.785411784e-3 / 60
TRUE = (3.5e-6, 4e-4, 0.5)  # K [m^3/(s Pa^0.5 A)], x0 [A], k
PS = 2980 * PSI
CONFIG = Path(__file__).resolve().parents[1] / "sweeps" / "fit_servovalve_bench.toml"


def eng(v):
    """4 significant digits with an SI prefix letter, as the bench writes them."""
    if v == 0:
        return "0"
    for p, f in (("G", 1e9), ("M", 1e6), ("k", 1e3), ("", 1.0), ("m", 1e-3), ("u", 1e-6),
                 ("n", 1e-9)):
        if abs(v) >= f:
            return f"{v / f:.4g}{p}"
    return f"{v:.4g}"


def write_bench(path, x, y, xunit, yunit, qty):
    head = "\t".join(f"{q} ({u}) - Plot {i}" for i in range(3)
                     for q, u in (("Current", xunit), (qty, yunit)))
    rows = [f"{eng(a)}\t{eng(b)}\t" + ("0\t3\t-30m\t0\t" if i < 2 else "\t\t\t\t")
            for i, (a, b) in enumerate(zip(x, y))]
    path.write_text(head + "\t\n" + "\n".join(rows) + "\n")


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f))


@pytest.fixture(scope="module")
def bench_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench")
    model = ValveTestModel(LeakyServovalve.symmetric(*TRUE))
    up = np.linspace(-25e-3, 25e-3, 61)
    x = np.concatenate([up, up[::-1]])  # both sweep directions, in file order
    near = np.concatenate([np.linspace(-3e-3, 3e-3, 61)] * 2)
    sup = Supply(PS)
    write_bench(folder / "leakage_full_range.txt", near,
                np.asarray(model.internal_leakage(jnp.asarray(near), sup)) / GPM, "mA", "GPM",
                "Flow")
    write_bench(folder / "pressure_gain.txt", near,
                np.asarray(model.load_pressure(jnp.asarray(near), sup)) / PSI, "mA", "psi",
                "Pressure")
    write_bench(folder / "flow_gain.txt", x,
                -np.asarray(model.control_flow(jnp.asarray(x), 1000 * PSI)) / GPM, "mA", "GPM",
                "Flow")
    return folder


@pytest.fixture(scope="module")
def fitted(bench_folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit")
    assert main(["fit", str(CONFIG), "--out", str(out), "--data", str(bench_folder),
                 "--no-figures"]) == 0
    return out


def test_fit_writes_model_with_uncertainties_and_provenance(fitted, bench_folder):
    m = tomllib.loads((fitted / "model.toml").read_text())
    est = [m["parameters"][n]["value"] for n in ("K", "x0", "k")]
    # data rounded to 4 significant digits: recovered to 0.3 %
    np.testing.assert_allclose(est, TRUE, rtol=3e-3)
    for n in ("K", "x0", "k"):
        se = m["parameters"][n]["standard_error"]
        assert 0 < se < 0.01 * m["parameters"][n]["value"]
    assert m["fit"]["converged"] is True
    assert set(m["fit"]["rms"]) == {"leakage", "pressure_gain", "flow_gain"}
    files = {Path(d["file"]).name: d for d in m["data"]}
    assert set(files) == {"leakage_full_range.txt", "pressure_gain.txt", "flow_gain.txt"}
    assert files["flow_gain.txt"]["points"] == 122 and len(files["flow_gain.txt"]["sha256"]) == 64
    assert m["conditions"]["supply_pressure"] == pytest.approx(PS)
    # the closed-form estimate beside it (rated flow includes the leaky lands: K a little high)
    assert m["closed_form"]["K"] == pytest.approx(TRUE[0], rel=0.02)


def test_predict_keeps_columns_and_row_order(fitted, tmp_path):
    inp = tmp_path / "in.csv"
    currents_ma = [3.0, -1.0, 0.0, 0.2, -7.5]
    with open(inp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "I [mA]"])
        for i, c in enumerate(currents_ma):
            w.writerow([i, c])
    out = tmp_path / "out.csv"
    assert main(["predict", str(fitted / "model.toml"), "--input", str(inp),
                 "--out", str(out)]) == 0
    rows = read_csv(out)
    assert rows[0] == ["step", "I [mA]", "Q_S_predicted [m^3/s]", "P_L_predicted [Pa]"]
    assert [r[0] for r in rows[1:]] == ["0", "1", "2", "3", "4"]
    m = tomllib.loads((fitted / "model.toml").read_text())
    valve = LeakyServovalve(*[np.asarray(m["valve"][f]) for f in (
        "supply_coefficients", "return_coefficients", "null_opening", "supply_leakage_gains",
        "return_leakage_gains", "transition_pressure")])
    read, supply = read_model_file(fitted / "model.toml")
    assert supply.supply_pressure == pytest.approx(PS)
    for f in VALVE_FIELDS:
        np.testing.assert_array_equal(getattr(read, f), getattr(valve, f))
    x = jnp.asarray(currents_ma) * 1e-3
    model = ValveTestModel(valve)
    np.testing.assert_allclose([float(r[2]) for r in rows[1:]],
                               model.internal_leakage(x, Supply(PS)), rtol=1e-12)
    np.testing.assert_allclose([float(r[3]) for r in rows[1:]],
                               model.load_pressure(x, Supply(PS)), rtol=1e-12, atol=1e-6)


def test_predict_reads_the_bench_format(fitted, bench_folder, tmp_path):
    out = tmp_path / "bench_pred.csv"
    assert main(["predict", str(fitted / "model.toml"), "--input",
                 str(bench_folder / "pressure_gain.txt"), "--out", str(out)]) == 0
    rows = read_csv(out)
    assert rows[0] == ["Current [A]", "Pressure [Pa]", "Q_S_predicted [m^3/s]",
                       "P_L_predicted [Pa]"]
    x = np.array([float(r[0]) for r in rows[1:]])
    assert x.size == 122 and x[0] == pytest.approx(-3e-3) and x[61] == pytest.approx(-3e-3)


def test_bad_inputs_give_clear_errors(fitted, bench_folder, tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.read_text().replace('sigma = "30 psi"', 'sigma = "30 m"'))
    assert main(["fit", str(bad), "--out", str(tmp_path / "o"), "--data",
                 str(bench_folder)]) == 2
    assert "curves.pressure_gain.sigma" in capsys.readouterr().err
    assert main(["fit", str(CONFIG), "--out", str(tmp_path / "o"), "--data",
                 str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err
    empty = tmp_path / "empty_folder"
    shutil.copytree(bench_folder, empty)
    (empty / "flow_gain.txt").write_text("")
    assert main(["fit", str(CONFIG), "--out", str(tmp_path / "o"), "--data", str(empty)]) == 2
    assert "flow_gain.txt: the file is empty" in capsys.readouterr().err
    nocur = tmp_path / "nocur.csv"
    nocur.write_text("P [psi]\n1\n")
    assert main(["predict", str(fitted / "model.toml"), "--input", str(nocur), "--out",
                 str(tmp_path / "x.csv")]) == 2
    assert "no column whose unit is a current" in capsys.readouterr().err
    wrong_kind = tmp_path / "kind.toml"
    wrong_kind.write_text('kind = "servo"\n' + CONFIG.read_text())
    assert main(["fit", str(wrong_kind), "--out", str(tmp_path / "o")]) == 2
    assert ("kind.toml: kind: expected 'actuator' or 'circuit', or no kind"
            in capsys.readouterr().err)
    no_flow = tmp_path / "no_flow.toml"
    text = CONFIG.read_text().replace("[curves.flow_gain]", '[curves.flow]\nkind = "leakage"')
    no_flow.write_text(text)
    assert main(["fit", str(no_flow), "--out", str(tmp_path / "o"), "--data",
                 str(bench_folder)]) == 2
    assert ("no_flow.toml: curves.flow.pressure_drop: unknown key; expected one of: file, "
            "kind, sigma, sign") in capsys.readouterr().err
    no_flow.write_text(text.replace('pressure_drop = "1000 psi"', ""))
    assert main(["fit", str(no_flow), "--out", str(tmp_path / "o"), "--data",
                 str(bench_folder)]) == 2
    assert ("no_flow.toml: curves: expected a curve of each kind ['leakage', 'pressure_gain', "
            "'flow_gain']; no 'flow_gain' curve") in capsys.readouterr().err


def test_fit_summary_is_strict_json_with_the_model_file_numbers(fitted):
    summary = json.loads((fitted / "summary.json").read_text())
    m = tomllib.loads((fitted / "model.toml").read_text())
    assert summary["parameters"] == m["parameters"]
    assert summary["channel_rms"] == m["fit"]["rms"]
    assert summary["closed_form"]["K"] == m["closed_form"]["K"]


def test_valve_fields_are_those_of_the_leaky_servovalve():
    assert VALVE_FIELDS == tuple(f.name for f in dataclasses.fields(LeakyServovalve))


@pytest.mark.parametrize("option, shown", [
    (["--initial-state", "model"], "--initial-state model"),
    (["--rate", "100"], "--rate 100.0"),
])
def test_predict_refuses_options_that_do_not_apply(fitted, tmp_path, capsys, option, shown):
    inp = tmp_path / "in.csv"
    inp.write_text("I [mA]\n1\n")
    out = tmp_path / "out.csv"
    assert main(["predict", str(fitted / "model.toml"), "--input", str(inp), "--out", str(out)]
                + option) == 2
    err = capsys.readouterr().err
    assert f"model.toml: {shown} does not apply to a fitted servovalve model" in err
    assert not out.exists()


def test_predict_names_the_known_formats_for_an_unknown_one(tmp_path, capsys):
    model = tmp_path / "model.toml"
    model.write_text('format = "something.else"\n')
    inp = tmp_path / "in.csv"
    inp.write_text("I [mA]\n1\n")
    assert main(["predict", str(model), "--input", str(inp), "--out",
                 str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert "model.toml: format: expected one of" in err and "'something.else'" in err
    assert "'hydrajax.fitted_valve.v1' (`hydrajax fit`)" in err
    assert "'hydrajax.fitted_actuator.v1'" in err


# --- the command line ------------------------------------------------------------------------


def test_help_lists_every_command_without_importing_them():
    code = ("import sys\n"
            "from hydrajax.faces.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print([m for m in sys.modules if m.startswith('hydrajax.faces.')"
            " and m.endswith('_cmd')])\n")
    env = dict(os.environ, COLUMNS="200")  # one line per command
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[1], env=env)
    lines = run.stdout.splitlines()
    assert lines[-1] == "[]"
    listed = {line.split()[0]: " ".join(line.split()[1:]) for line in lines
              if line.startswith("    ") and not line.startswith("     ")}
    assert list(listed) == ["run", "fit", "predict", "chart", "diagnose", "linearise", "design"]
    assert listed == {name: help_line for name, (_, help_line) in COMMANDS.items()}


@pytest.mark.parametrize("name", list(COMMANDS))
def test_each_command_module_registers_its_command_with_the_listed_help(name):
    parser = build_parser(name)
    sub = next(a for a in parser._actions if a.dest == "subcommand")
    shown = {a.dest: a.help for a in sub._choices_actions}
    assert shown[name] == COMMANDS[name][1]
    assert sub.choices[name].description  # the command's own help, from its module
    assert sub.choices[name].get_default("func") is not None


def test_command_help_is_the_full_help(capsys):
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    out = capsys.readouterr().out
    assert "usage: hydrajax fit [-h] --out OUT" in out and "--no-figures" in out
    assert 'kind = "actuator"' in out


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == "0.1.0"


@pytest.mark.parametrize("name", list(COMMANDS))
def test_command_help_shows_no_docstring_markup(name, capsys):
    """Descriptions come from module docstrings; ``x`` and :func:`x` markup is removed
    before wrapping, so a terminal shows plain text."""
    with pytest.raises(SystemExit):
        main([name, "--help"])
    out = capsys.readouterr().out
    assert f"usage: hydrajax {name}" in out
    assert "``" not in out and ":func:" not in out and ":class:" not in out
