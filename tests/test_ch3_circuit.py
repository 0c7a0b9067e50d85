"""The Chapter 3 study with the full model given as a circuit file
(sweeps/ch3_circuit.toml, circuits/ch3_plant.toml): the same e_∞ and e_2, with
variable and with constant chamber volumes, as sweeps/ch3_accuracy.toml scenario
by scenario, the circuit's frequency and start
taken from the simplified model's derived quantities (``from_derived``), and the
errors a wrong ``from_derived`` entry gets.

Both sweeps cut to one valve and three frequencies of two Table 3.1 sets."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from hydrajax.faces.config import ConfigError, load_config
from hydrajax.workflows.sweep import TimeGrid, expand, plan_sweep, run_sweep
from hydrajax.workflows.sweep.scenario import _model_params

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"
RATIOS = (0.05, 0.3, 1.0)
SETS = (0, 3)  # nominal; 10 m with β/10 (f_h = 16 Hz)


def _cut(spec):
    axes = []
    for ax in spec.axes:
        if ax.name == "set":
            ax = dataclasses.replace(ax, values=tuple(tuple(v[j] for j in SETS) for v in ax.values),
                                     labels=tuple(ax.labels[j] for j in SETS))
        elif ax.name == "lap":
            ax = dataclasses.replace(ax, values=tuple(v[1:] for v in ax.values),
                                     labels=ax.labels[1:])
        elif ax.name == "f_over_fh":
            ax = dataclasses.replace(ax, values=(RATIOS,))
        axes.append(ax)
    return dataclasses.replace(spec, axes=tuple(axes), time=TimeGrid(6, 100, 2))


def _run(name):
    spec = _cut(load_config(SWEEPS / f"{name}.toml").spec)
    return spec, run_sweep(plan_sweep(spec, chunk_size=6)).dataset


@pytest.fixture(scope="module")
def both():
    return _run("ch3_accuracy")[1], _run("ch3_circuit")


def test_the_circuit_file_gives_chapter_3s_errors(both):
    """The same equations from a circuit file: e_∞ and e_2 per scenario equal to the
    Chapter 3 sweep's to within the integration error, and the same statuses. The
    two programs differ in the circuit's state order and in which values are
    program inputs, so the adaptive steps differ by rounding: on the whole grid
    276 of 344 e_∞ are equal to the bit and the rest within 2.4e-5 relative (on
    this cut 4.7e-6), against an integration error of e_∞ of about 5e-5 at these
    tolerances (the change of e_∞ when both are divided by ten, benchmarks/NOTES.md).
    A 1 % change of β moves e_∞ here by far more than the 1e-4 allowed."""
    ref, (_, got) = both
    for metric in ("e_inf", "e_2", "e_inf_cv", "e_2_cv"):
        a, b = ref[metric].values, got[metric].values
        assert np.array_equal(np.isnan(a), np.isnan(b)), metric
        ok = np.isfinite(a)
        assert ok.sum() >= 4, "too few scenarios inside the stroke to compare"
        np.testing.assert_allclose(b[ok], a[ok], rtol=1e-4, atol=0)
    for model in ("nonlinear", "nonlinear_cv"):
        np.testing.assert_array_equal(got[f"status_{model}"].values, ref[f"status_{model}"].values)
    assert not np.array_equal(got["e_inf"].values[0], got["e_inf"].values[1])  # the sets differ


def test_frequency_and_start_come_from_the_chapter_3_model(both):
    """The circuit's sine frequency is (f/f_h)·f_h with f_h = 2A√(β/(m V_t))/2π, eq.
    (3.9), written out here; its start is the −D/2 the Chapter 3 models use, D
    the quasi-static travel over the first half period, eq. (3.3) at P_L = 0 (a
    midpoint sum of the valve law written out here)."""
    spec, ds = both[1]
    grid = expand(spec)
    nonlinear = next(m for m in spec.models if m.name == "nonlinear")
    alpha, stroke, ps, pr, av = 10e-6, 10e-3, 16e6, 0.37e6, 15e-3
    lap = -1e-3
    for i in range(grid.size):
        theta = {k: float(np.asarray(v)[i]) for k, v in grid.values.items()}
        p = _model_params(spec, nonlinear, theta)
        a, beta, m, vt = (theta["cylinder.area"], theta["cylinder.bulk_modulus"],
                          theta["load.mass"], theta["cylinder.total_volume"])
        f = theta["input.frequency_ratio"] * 2 * a * math.sqrt(beta / (m * vt)) / (2 * math.pi)
        assert float(p["elements.valve.command.frequency"]) == pytest.approx(f, rel=1e-12)
        th = (np.arange(4096) + 0.5) * math.pi / 4096
        xv = av * np.sin(th)
        q = alpha * math.sqrt((ps - pr) / 2) * np.mean(np.clip(xv + lap, 0, stroke)
                                                       - np.clip(-xv + lap, 0, stroke))
        d = q * math.pi / (2 * math.pi * f) / a
        # the sweep's quadrature has 1024 midpoints: O(1/n²) from the kinks at ±ε
        assert float(p["elements.cylinder.initial_position"]) == pytest.approx(
            -min(d / 2, 0.025), rel=1e-4)
    np.testing.assert_array_equal(ds["initial_position"].values.ravel() < 0, True)


def _spec_with(tmp_path, text_change):
    """The shipped sweep with one line changed, written beside a copy of its circuit."""
    text = (SWEEPS / "ch3_circuit.toml").read_text()
    old, new = text_change
    assert old in text
    (tmp_path / "circuits").mkdir()
    (tmp_path / "circuits" / "ch3_plant.toml").write_text(
        (SWEEPS / "circuits" / "ch3_plant.toml").read_text())
    path = tmp_path / "ch3_circuit.toml"
    path.write_text(text.replace(old, new))
    return load_config(path, smoke=True).spec


LINK = '"elements.cylinder.initial_position" = "simplified.initial_position"'


@pytest.mark.parametrize("new, key, words", [
    ('"elements.cylinder.initial_position" = "simplified.centred"',
     "models.nonlinear.from_derived.elements.cylinder.initial_position",
     "a derived quantity of model 'simplified'"),
    ('"elements.cylinder.initial_position" = "other.initial_position"',
     "models.nonlinear.from_derived.elements.cylinder.initial_position", "another model"),
    ('"elements.cylinder.initial_position" = "simplified.natural_frequency"',
     "models.nonlinear.from_derived.elements.cylinder.initial_position",
     "simplified.natural_frequency is in Hz; elements.cylinder.initial_position expects m"),
    ('"elements.cylinder.mass" = "simplified.initial_position"',
     "models.nonlinear.from_derived.elements.cylinder.mass", "also set by an axis"),
    ('"cylinder.piston" = "simplified.initial_position"',
     "models.nonlinear.from_derived.cylinder.piston", "a parameter of model 'nonlinear'"),
])
def test_a_wrong_from_derived_entry_is_named(tmp_path, new, key, words):
    """One line naming the file, the entry's key and what was expected."""
    with pytest.raises(ConfigError) as err:
        _spec_with(tmp_path, (LINK, new))
    lines = str(err.value).splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{tmp_path / 'ch3_circuit.toml'}: {key}: ")
    assert words in lines[0], lines[0]


def test_a_from_derived_target_also_under_parameters_is_refused(tmp_path):
    """A value under [parameters] for a parameter that a derived quantity sets would be
    replaced without a word: refused, naming the entry and the other source."""
    with pytest.raises(ConfigError) as err:
        _spec_with(tmp_path, ("[parameters.initial]", '[parameters.elements]\n'
                                                      '"cylinder.initial_position" = "-5 mm"\n\n'
                                                      "[parameters.initial]"))
    lines = str(err.value).splitlines()  # one per model that takes it from the derived one
    assert len(lines) == 2, lines
    for line, model in zip(lines, ("nonlinear", "nonlinear_cv")):
        assert line.startswith(f"{tmp_path / 'ch3_circuit.toml'}: models.{model}.from_derived."
                               "elements.cylinder.initial_position: "), line
        assert "also set under [parameters]" in line, line


def test_a_from_derived_source_without_its_quantity_name_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"models\.nonlinear\.from_derived\.elements\.cylinder"
                                          r"\.initial_position: MODEL\.QUANTITY"):
        _spec_with(tmp_path, (LINK, '"elements.cylinder.initial_position" = "simplified"'))
