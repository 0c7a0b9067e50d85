"""Sensitivities by forward-mode autodiff through the solve, against central
finite differences in float64 (one compiled function gives both)."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hydrajax.faces.config import load_config
from hydrajax.workflows.sweep import SensitivitySpec, SolverSpec, compile_plan, plan_sweep, run_sweep
from hydrajax.workflows.sweep.scenario import sensitivity_names

TINY = Path(__file__).resolve().parent / "fixtures" / "sweeps" / "tiny.toml"
PATHS = ("cylinder.bulk_modulus", "load.mass")
H = 1e-4  # relative step of the central differences


@pytest.fixture(scope="module")
def setup():
    base = load_config(TINY).spec
    spec = dataclasses.replace(
        base, axes=(), parameters={**base.parameters, "input.frequency": 75.0, "valve.lap": 1e-3},
        solver=SolverSpec("tsit5", 1e-11, 1e-13, 20000),
        sensitivities=(SensitivitySpec("q_rms", PATHS),), traces=())
    plan = plan_sweep(spec, chunk_size=5)
    return spec, plan, compile_plan(plan)


def _central_difference_inputs(spec):
    """The base point, then ± a relative step H in each of PATHS."""
    p0 = np.array([spec.parameters[p] for p in PATHS])
    rows = [p0.copy()]
    for j in range(len(PATHS)):
        for sign in (+1, -1):
            r = p0.copy()
            r[j] *= 1 + sign * H
            rows.append(r)
    return p0, {p: np.array([r[j] for r in rows]) for j, p in enumerate(PATHS)}


def test_forward_mode_matches_central_differences(setup):
    spec, plan, compiled = setup
    p0, inputs = _central_difference_inputs(spec)
    out = {k: np.asarray(v) for k, v in compiled.call(inputs).items()}
    assert np.all(out["status_full"] == 0)
    m = out["q_rms"]
    for j, p in enumerate(PATHS):
        raw, norm = sensitivity_names("q_rms", p)
        fd = (m[1 + 2 * j] - m[2 + 2 * j]) / (2 * H * p0[j])
        assert out[raw][0] == pytest.approx(fd, rel=2e-5), p
        assert out[norm][0] == pytest.approx(fd * p0[j] / m[0], rel=2e-5), p
        assert abs(out[norm][0]) > 1e-3  # a real dependence, not a vacuous 0 == 0


def test_sensitivities_are_stored(setup, tmp_path):
    """The stored dataset holds the sensitivities of its own metric: ∂q_rms/∂p equal to
    a central difference of q_rms (the same compiled function at p(1 ± H)), and the
    normalised one (p/q_rms)·∂q_rms/∂p, with their units."""
    spec, plan, compiled = setup
    ds = run_sweep(plan, tmp_path, compiled=compiled).dataset
    p0, inputs = _central_difference_inputs(spec)
    m = np.asarray(compiled.call(inputs)["q_rms"])
    assert float(ds["q_rms"]) == pytest.approx(m[0], rel=1e-12)
    for j, p in enumerate(PATHS):
        raw, norm = sensitivity_names("q_rms", p)
        fd = (m[1 + 2 * j] - m[2 + 2 * j]) / (2 * H * p0[j])
        assert float(ds[raw]) == pytest.approx(fd, rel=2e-5), p
        assert float(ds[norm]) == pytest.approx(float(ds[raw]) * p0[j] / float(ds["q_rms"]),
                                                rel=1e-12), p
    raw, norm = sensitivity_names("q_rms", "load.mass")
    assert ds[raw].attrs["units"] == "(m^3/s)/(kg)"
    assert ds[norm].attrs["units"] == "1"
