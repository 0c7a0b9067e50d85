"""`hydrajax fit` and `hydrajax predict` end to end on bench files written by the
test from a known valve (never the real data)."""

import csv
import shutil
import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax import LeakyServovalve, Supply
from hydrajax.faces.cli import main
from hydrajax.workflows.fitting import ValveTestModel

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
    assert rows[0] == ["step", "I [mA]", "Q_S [m^3/s]", "P_L [Pa]"]
    assert [r[0] for r in rows[1:]] == ["0", "1", "2", "3", "4"]
    m = tomllib.loads((fitted / "model.toml").read_text())
    valve = LeakyServovalve(*[np.asarray(m["valve"][f]) for f in (
        "supply_coefficients", "return_coefficients", "null_opening", "supply_leakage_gains",
        "return_leakage_gains", "transition_pressure")])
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
    assert rows[0] == ["Current [A]", "Pressure [Pa]", "Q_S [m^3/s]", "P_L [Pa]"]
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
