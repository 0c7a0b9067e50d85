"""Sweep configuration files: validation (exact messages), units, grid expansion,
``--dry-run``. Nothing here compiles."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from hydrajax.faces.cli import main
from hydrajax.faces.config import ConfigError, load_config
from hydrajax.faces.figures.sweep import ANALYSIS_FIGURES
from hydrajax.kernel import ToleranceWarning
from hydrajax.workflows.sweep import SweepSpecError, analysis_names, expand, plan_sweep
from hydrajax.workflows.sweep.metrics import metric_names
from hydrajax.workflows.sweep.models import model_names

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "tests" / "fixtures" / "sweeps" / "tiny.toml"
DEFAULT = ROOT / "sweeps" / "default.toml"


def write(tmp_path, text, name="cfg.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def variant(tmp_path, old, new, base=TINY):
    text = base.read_text()
    assert old in text
    return write(tmp_path, text.replace(old, new, 1))


def error_of(path):
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return str(info.value)


# --- bad files: one message naming file, key path and expectation ------------------

BAD = [
    ("rtol = 1e-8", "rtol = -1e-8", "solver.rtol: Input should be greater than 0 (got -1e-08)"),
    ("max_steps = 20000", "max_steps = 20000\nmaxsteps = 3",
     "solver.maxsteps: unknown key; expected one of: atol, dt0, max_steps, name, rtol"),
    ('name = "tsit5"', 'name = "euler"',
     "solver.name: Input should be 'bosh3', 'dopri5', 'dopri8', 'kvaerno3', 'kvaerno5' or 'tsit5' "
     "(got 'euler')"),
    ("periods = 4", 'periods = "4"', "time.periods: Input should be a valid integer (got '4')"),
    ("metric_periods = 1", "metric_periods = 3",
     "time.metric_periods: at most periods/2 = 2 (the periodicity measure compares the last 3 "
     "periods with the 3 before; got 3)"),
    ("points_per_period = 32", "points_per_period = 8",
     "time.points_per_period: Input should be greater than or equal to 16 (got 8)"),
    ("mass = 20", "mass = 20\nmas = 3",
     "parameters.load.mas: unknown parameter; expected one of: damping, mass, stiffness"),
    ("mass = 20", 'mass = "20 mm"',
     "parameters.load.mass: expected a quantity convertible to kg (got '20 mm', of dimension [length])"),
    ('amplitude = "15 mm"', "amplitude = 0", "parameters.input.amplitude: expected > 0 m (got 0)"),
    ('amplitude = "15 mm"', 'amplitude = "-1.5 cm"',
     "parameters.input.amplitude: expected > 0 m (got '-1.5 cm')"),
    ('area = "5.8 cm^2"\n', "",
     "parameters.cylinder.area: required parameter missing (A_p, piston area (both sides) [m^2])"),
    ('builder = "valve_cylinder"', 'builder = "valve_cylindre"',
     "models.full.builder: unknown model builder 'valve_cylindre'; expected one of: "
     + ", ".join(model_names())),
    ('values = ["1 mm", "-1 mm"]', 'values = ["1 mm", "-12 mm"]',
     "axes[0].values: expected |valve.lap| < valve.spool_stroke (got lap -0.012 m with "
     "spool_stroke 0.01 m)"),
    ('values = ["1 mm", "-1 mm"]', 'values = ["1 mm", "1 bar"]',
     "axes[0].values[1]: expected a quantity convertible to m (got '1 bar', of dimension "
     "[mass] / [length] / [time] ** 2)"),
    ('values = ["1 mm", "-1 mm"]', 'linspace = { start = "1 mm", stop = "-1 mm" }',
     "axes[0].linspace.num: required key missing"),
    ('path = "valve.lap"', 'path = "valve.lapp"',
     "axes[0].path: unknown parameter 'valve.lapp'; expected one of: "),
    ('path = "input.frequency"', 'path = "cylinder.constant_volume"',
     "axes[1].path: cylinder.constant_volume is a static bool parameter and cannot be swept"),
    ('name = "frequency"', 'name = "lap"', "axes[1].name: a name not used by another axis (got 'lap')"),
    ('name = "frequency"', 'name = "q_rms"', "axes[1].name: a name that is not a result variable (got 'q_rms')"),
    ('kind = "rms"', 'kind = "rmse"', "metrics.q_rms.kind: unknown metric kind 'rmse'; expected one of: "
                                      + ", ".join(metric_names())),
    ('model = "full"', 'model = "full"\norder = 2',
     "metrics.q_rms.order: unknown key; expected one of: kind, model, output"),
    ('model = "full"', 'model = "fulll"',
     "metrics.q_rms: model 'fulll' is not one of the configured models (full)"),
    ('output = "Q_L"', 'output = "Q_X"',
     "metrics.q_rms.output: an output of model full: F, P_L, Q_1, Q_2, Q_L, x_v (got 'Q_X')"),
    ('headline = ["q_rms"]', 'headline = ["q_rmss"]',
     "summary.headline[0]: one of the metrics (q_rms) (got 'q_rmss')"),
    ('headline = ["q_rms"]', 'headline = ["q_rms"]\nanalyses = ["ch3_chart", "ch4_leakage"]',
     "summary.analyses[1]: unknown analysis 'ch4_leakage'; expected one of: "
     + ", ".join(analysis_names())),
    ('traces = ["Q_L"]', 'traces = ["Q_L"]\nfigures = [{ kind = "metrics", file = "a", metrics = ["q_rms"], x = "f" }]',
     "outputs.figures[0].x: an axis name or result variable (got 'f')"),
    ('traces = ["Q_L"]', 'traces = ["Q_L"]\nfigures = [{ kind = "metrics", file = "a", metrics = ["q_rms"], '
                         'x = "frequency", select = { gap = 1 } }]',
     "outputs.figures[0].select.gap: an axis name (lap, frequency)"),
    ('traces = ["Q_L"]', 'traces = ["Q_L"]\nfigures = [{ kind = "metrics", file = "a", metrics = ["q_rms"], '
                         'x = "frequency", lines = "lap", select = { lap = "1 mm" } }]',
     "outputs.figures[0].select.lap: an axis other than the figure's lines"),
    # float64 resolves 2.2e-16; a step's error estimate carries tens of that in rounding
    ("rtol = 1e-8", "rtol = 1e-17", "solver.rtol: expected >= 2.2e-16 (got 1e-17): float64 does "
                                    "not represent relative differences below ε = 2.2e-16"),
    ("atol = 1e-10", 'atol = "1e-10 m"', "solver.atol: tolerances are plain numbers without units"),
    ('traces = ["Q_L"]', 'traces = ["Q_L"]\nfigures = [{ kind = "trace", file = "a", output = "Q_L", colour = 1 }]',
     "outputs.figures[0].colour: unknown key; expected one of: file, kind, output, select, title"),
]


@pytest.mark.parametrize("old,new,expected", BAD, ids=[b[2].split(":")[0] for b in BAD])
def test_bad_config_message(tmp_path, old, new, expected):
    path = variant(tmp_path, old, new)
    message = error_of(path)
    assert message.startswith(f"{path}: {expected}"), message
    assert {"incompressible", "valve_cylinder"} <= set(model_names())
    assert {"max_abs", "relative_error", "rms"} <= set(metric_names())


def test_unknown_analysis_is_refused_before_the_run(tmp_path, capsys):
    """The analyses are the registered ones (the studies register theirs); the CLI
    refuses an unknown name with exit 2, and the engine refuses it in a spec."""
    assert {"ch3_accuracy", "ch3_chart", "ch5_robustness"} <= set(analysis_names())
    assert set(ANALYSIS_FIGURES) <= set(analysis_names())  # figures of registered analyses only
    path = variant(tmp_path, 'headline = ["q_rms"]', 'headline = ["q_rms"]\nanalyses = ["nope"]')
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: invalid configuration\n{path}: summary.analyses[0]: unknown "
                          "analysis 'nope'; expected one of: ch3_accuracy, ch3_chart,"), err
    spec = load_config(TINY).spec
    with pytest.raises(SweepSpecError, match=r"summary.analyses\[0\].*got 'nope'"):
        plan_sweep(dataclasses.replace(spec, analyses=("nope",)))


@pytest.mark.parametrize("old,new,expected", [
    ("rtol = 1e-8", "rtol = 1e-15", "rtol = 1e-15 is below 1e-14: float64 rounding"),
    ("atol = 1e-10", "atol = 1e-17", "atol = 1e-17 is below ε = 2.2e-16"),
])
def test_tolerances_float64_cannot_use_are_warned_about(tmp_path, old, new, expected):
    """Allowed but pointless: the warning says why (measured: see kernel.solver.USEFUL_RTOL)."""
    with pytest.warns(ToleranceWarning, match=re.escape(expected)):
        load_config(variant(tmp_path, old, new))


def test_unknown_top_level_key(tmp_path):
    path = write(tmp_path, "colour = 'red'\n" + TINY.read_text())
    assert error_of(path) == (
        f"{path}: colour: unknown key; expected one of: axes, description, metrics, models, name, "
        "outputs, parameters, sensitivities, smoke, solver, summary, time")


def test_several_errors_in_one_message(tmp_path):
    text = TINY.read_text().replace("rtol = 1e-8", "rtol = 0").replace("atol = 1e-10", "atol = -1")
    path = write(tmp_path, text)
    assert error_of(path) == (
        f"{path}: solver.rtol: Input should be greater than 0 (got 0)\n"
        f"{path}: solver.atol: Input should be greater than 0 (got -1)")


def test_inconsistent_supply(tmp_path):
    path = variant(tmp_path, 'return_pressure = "3.7 bar"', 'return_pressure = "170 bar"')
    assert error_of(path) == (
        f"{path}: parameters.supply.supply_pressure: expected supply.supply_pressure > "
        "supply.return_pressure (got 1.6e+07 Pa <= 1.7e+07 Pa)")


def test_frequency_given_twice(tmp_path):
    path = variant(tmp_path, 'amplitude = "15 mm"', 'amplitude = "15 mm"\nfrequency_ratio = 0.5')
    assert error_of(path) == (f"{path}: parameters.input: expected exactly one of input.frequency [Hz] "
                              "and input.frequency_ratio [1] (got 2)")


def test_not_toml(tmp_path):
    path = write(tmp_path, "solver = [\n")
    assert error_of(path).startswith(f"{path}: not valid TOML (")


def test_missing_file(tmp_path):
    assert error_of(tmp_path / "nope.toml") == f"{tmp_path / 'nope.toml'}: cannot read the file (No such file or directory)"


# --- good files ----------------------------------------------------------------------

def test_units_converted_to_si():
    spec = load_config(TINY).spec
    p = spec.parameters
    assert p["supply.supply_pressure"] == pytest.approx(1.6e7, rel=1e-15)
    assert p["supply.return_pressure"] == pytest.approx(3.7e5, rel=1e-15)
    assert p["cylinder.area"] == pytest.approx(5.8e-4, rel=1e-15)
    assert p["cylinder.total_volume"] == pytest.approx(40e-6, rel=1e-15)
    assert p["load.mass"] == 20.0
    assert p["cylinder.leakage_coefficient"] == pytest.approx(1.8e-11, rel=1e-15)
    assert spec.axes[0].values == ((0.001, -0.001),)
    assert spec.axes[1].values == ((2.0, 75.0),)
    assert p["cylinder.constant_volume"] is False  # default filled in


def test_flow_units(tmp_path):
    # 40 L/min = 40e-3/60 m^3/s; 1 bar = 1e5 Pa
    from hydrajax.units import to_si

    assert to_si("40 L/min", "m^3/s") == pytest.approx(40e-3 / 60, rel=1e-14)
    assert to_si("137.9 bar", "Pa") == pytest.approx(1.379e7, rel=1e-14)
    assert to_si("25 mA", "A") == pytest.approx(0.025, rel=1e-14)
    assert to_si("0.7 mm", "m") == pytest.approx(7e-4, rel=1e-14)


def test_unit_definitions_cached_per_user_and_a_broken_cache_file_is_reparsed(tmp_path):
    """The registry keeps pint's parsed definitions in the per-user cache folder
    (here ``$XDG_CACHE_HOME/pint``); a cache file cut short (another process
    still writing it, or killed while writing) still gives the same conversions."""
    import os
    import subprocess
    import sys

    probe = ("from hydrajax.units import to_si; "
             "print(repr(to_si('137.9 bar', 'Pa')), repr(to_si('40 L/min', 'm^3/s')))")
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path))

    def run():
        out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        return out.stdout

    first = run()
    stored = sorted((tmp_path / "pint").glob("*.pickle"))
    assert stored, "no parsed definitions stored"
    for f in stored:
        f.write_bytes(f.read_bytes()[:100])
    assert run() == first
    assert [float(v) for v in first.split()] == pytest.approx([1.379e7, 40e-3 / 60], rel=1e-14)


def test_linspace_logspace_and_zipped_sets(tmp_path):
    text = TINY.read_text()
    text = text.replace('values = ["1 mm", "-1 mm"]', 'linspace = { start = "-1 mm", stop = "1 mm", num = 3 }')
    text = text.replace('values = ["2 Hz", "75 Hz"]', 'logspace = { start = "1 Hz", stop = "100 Hz", num = 3 }')
    text += """
[[axes]]
name = "set"
labels = ["nominal", "light"]
sets = { "load.mass" = ["20 kg", "2 kg"], "cylinder.bulk_modulus" = ["610 MPa", "6.1 GPa"] }
"""
    spec = load_config(write(tmp_path, text)).spec
    lap, freq, sets = spec.axes
    np.testing.assert_allclose(lap.values[0], [-1e-3, 0.0, 1e-3], atol=1e-18)
    np.testing.assert_allclose(freq.values[0], [1.0, 10.0, 100.0], rtol=1e-14)
    assert sets.paths == ("load.mass", "cylinder.bulk_modulus")
    assert sets.values == ((20.0, 2.0), (6.1e8, 6.1e9))
    grid = expand(spec)
    assert grid.shape == (3, 3, 2)
    # C order: the last axis varies fastest; zipped paths move together
    np.testing.assert_array_equal(grid.index["set"][:4], [0, 1, 0, 1])
    np.testing.assert_array_equal(grid.index["lap"], np.repeat([0, 1, 2], 6))
    assert np.all((grid.values["load.mass"] == 20.0) == (grid.values["cylinder.bulk_modulus"] == 6.1e8))
    np.testing.assert_allclose(grid.values["input.frequency"][:6], [1, 1, 10, 10, 100, 100], rtol=1e-14)

    smoke = load_config(write(tmp_path, text), smoke=True).spec
    assert [a.size for a in smoke.axes] == [2, 2, 2]
    np.testing.assert_allclose(smoke.axes[1].values[0], [1.0, 100.0], rtol=1e-14)


def test_zipped_axis_needs_labels_and_equal_lengths(tmp_path):
    base = TINY.read_text()
    path = write(tmp_path, base + '\n[[axes]]\nname = "set"\nsets = { "load.mass" = [1, 2] }\n')
    assert error_of(path) == f"{path}: axes[2].labels: required for a zipped axis (one name per set)"
    path = write(tmp_path, base + '\n[[axes]]\nname = "set"\nlabels = ["a", "b"]\n'
                                  'sets = { "load.mass" = [1, 2], "cylinder.bulk_modulus" = [1e9] }\n')
    assert error_of(path) == f"{path}: axes[2].sets: lists of equal length (got lengths 2, 1)"


def test_default_config_is_valid():
    spec = load_config(DEFAULT).spec
    assert [m.builder for m in spec.models] == ["valve_cylinder", "incompressible"]
    assert [a.size for a in spec.axes] == [2, 8]
    p = spec.parameters  # thesis Section 3.4 nominal values
    assert p["valve.flow_coefficient"] == pytest.approx(10e-6)
    assert p["cylinder.bulk_modulus"] == pytest.approx(6.1e8)
    assert p["input.amplitude"] == pytest.approx(1.5 * p["valve.spool_stroke"])


CH5 = ROOT / "sweeps" / "ch5_bulk_modulus.toml"


def test_models_option_keeps_what_reads_the_named_models():
    full = load_config(CH5)
    cut = load_config(CH5, models=["sp"])
    assert [m.name for m in full.spec.models] == ["sp", "fl", "pid"]
    assert [m.name for m in cut.spec.models] == ["sp"]
    kept = {m.name for m in cut.spec.metrics}
    assert kept == {m.name for m in full.spec.metrics if m.name.endswith("_sp")}
    assert kept  # the SP metrics stay
    for fig in cut.config.outputs.figures:
        if fig.kind == "metrics":
            assert fig.metrics and set(fig.metrics) <= kept
    assert set(cut.config.summary.headline) == set(full.config.summary.headline) & kept
    assert cut.spec.axes == full.spec.axes


def test_models_option_unknown_name():
    with pytest.raises(ConfigError) as info:
        load_config(CH5, models=["sp", "lqr"])
    assert str(info.value) == (f"{CH5}: models: --models sp,lqr: expected names of [models] "
                               "entries, some of: sp, fl, pid")


def test_dry_run(capsys):
    assert main(["run", str(TINY), "--dry-run", "--chunk-size", "3"]) == 0
    out = capsys.readouterr().out
    assert "scenarios: 4 = 2 x 2" in out
    assert "chunks: 2 of 3 on 1 device(s)" in out
    assert "estimated memory:" in out


def test_dry_run_bad_config_exit_code(tmp_path, capsys):
    path = variant(tmp_path, "rtol = 1e-8", "rtol = -1e-8")
    assert main(["run", str(path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err == f"error: invalid configuration\n{path}: solver.rtol: Input should be greater than 0 (got -1e-08)\n"


def test_default_chunk_size_bounded_by_memory(monkeypatch):
    from hydrajax.workflows.sweep import engine

    spec = load_config(TINY).spec
    per = plan_sweep(spec, chunk_size=1).bytes_per_scenario
    monkeypatch.setattr(engine, "available_memory", lambda: int(2.5 * per / engine.DEFAULT_MEMORY_FRACTION))
    assert plan_sweep(spec).chunk_size == 2
    monkeypatch.setattr(engine, "available_memory", lambda: 10**15)
    assert plan_sweep(spec).chunk_size == 4  # never more than the scenarios


def test_components_build_from_traced_parameters():
    # the sweep builds systems inside jit/vmap: construction checks must not
    # convert traced values (regression: cylinder volume check, supply message)
    import jax

    import hydrajax as hj

    @jax.jit
    def build(area, return_pressure):
        cyl = hj.DoubleActingCylinder.symmetric(area, 40e-6, 0.05, 6.1e8)
        sup = hj.Supply(1.6e7, return_pressure)
        return cyl.areas[0] + sup.return_pressure

    assert float(build(5.8e-4, 3.7e5)) == pytest.approx(5.8e-4 + 3.7e5)
