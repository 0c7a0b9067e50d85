"""Chapter 5 sweep extensions: builders, tracking metrics and the ch5_robustness
analysis and figure (no simulation)."""

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pydantic
import pytest
import xarray as xr

import hydrajax as hj
from hydrajax.faces.config import load_config
from hydrajax.faces.figures.bulk_modulus_robustness import nominal_traces, trajectory_error_nominal
from hydrajax.systems.linear import routh_hurwitz_boundary
from hydrajax.systems.tracking_loop import TrackingLoop
import hydrajax.workflows.bulk_modulus_robustness as robustness
from hydrajax.workflows.bulk_modulus_robustness import tracking
from hydrajax.workflows.sweep.analyses import get_analysis
from hydrajax.workflows.sweep.metrics import get_metric
from hydrajax.workflows.sweep.models import get_model

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"


def _window(sigma_t, periods=10, n=100):
    """A periodic 'forced' part plus a decaying/growing 'free' mode at another frequency."""
    k = np.arange(periods * n) / n  # time in periods
    forced = 1e-3 * np.sin(2 * np.pi * k)
    free = 1e-4 * np.exp(sigma_t * k) * np.sin(2 * np.pi * 1.37 * k)
    return jnp.asarray(forced + free), jnp.asarray(0.05 * np.sin(2 * np.pi * k))


@pytest.mark.parametrize("sigma_t", [-0.3, 0.05])
def test_growth_per_period_recovers_the_free_mode(sigma_t):
    metric = get_metric("growth_per_period")
    opts = metric.options(model="sp", window_periods=10)
    e, xd = _window(sigma_t)
    got = float(metric(opts, {("sp", "tracking_error"): e, ("sp", "reference"): xd}))
    # the per-period RMS of a non-harmonic mode beats; the fit is good to ~0.01 per period
    assert got == pytest.approx(sigma_t, abs=1e-2) and np.sign(got) == np.sign(sigma_t)


def test_last_period_max_abs_and_bad_window():
    metric = get_metric("last_period_max_abs")
    e, _ = _window(-0.3)
    opts = metric.options(model="sp", window_periods=10)
    expected = np.max(np.abs(np.asarray(e)[-100:]))
    assert float(metric(opts, {("sp", "tracking_error"): e})) == expected
    with pytest.raises(ValueError, match="window_periods=7"):
        metric(metric.options(model="sp", window_periods=7), {("sp", "tracking_error"): e})


@pytest.mark.parametrize("name", ["ch5_singular_perturbation", "ch5_feedback_linearising",
                                  "ch5_pid"])
def test_builders_report_the_tracking_error(name):
    builder = get_model(name)
    p = {path: spec.default for path, spec in builder.parameters.items()}
    p["cylinder.bulk_modulus"] = 2 * robustness.NOMINAL_BULK_MODULUS
    sys = builder.build(p)
    assert isinstance(sys, TrackingLoop)
    assert builder.excitation_frequency(p) == robustness.SINE_FREQUENCY
    assert float(builder.derived(p)["beta_ratio"].value) == 2.0
    y = sys.initial_state() + jnp.asarray([1e-3] + [0.0] * (sys.initial_state().shape[0] - 1))
    out = sys.outputs(0.0123, y)
    xd = float(robustness.sine_reference()(0.0123))
    assert float(out["tracking_error"]) == pytest.approx(float(y[0]) - xd, abs=1e-15)
    assert float(out["reference"]) == pytest.approx(xd, abs=1e-15)
    # β enters the plant only as Ṗ_i = β/V_i·(…): replacing it scales the pressure
    # rates by β_new/β and leaves the rest of the vector field alone
    loop_ = sys.plant if name == "ch5_pid" else sys
    beta_new = 0.3 * robustness.NOMINAL_BULK_MODULUS
    dy = np.asarray(loop_.vector_field(0.0123, y))
    dy_new = np.asarray(tracking.with_bulk_modulus(loop_, beta_new).vector_field(0.0123, y))
    assert np.all(np.abs(dy[2:4]) > 0)
    np.testing.assert_allclose(dy_new[2:4], dy[2:4] * beta_new / p["cylinder.bulk_modulus"],
                               rtol=1e-12)
    np.testing.assert_array_equal(np.delete(dy_new, [2, 3]), np.delete(dy, [2, 3]))
    p["reference.large_displacement"] = True
    assert builder.excitation_frequency(p) == 1.0 / robustness.SPLINE_PERIOD


def test_fraction_at_limit_counts_samples_at_or_beyond_the_limit():
    metric = get_metric("fraction_at_limit")
    opts = metric.options(model="sp", limit=1e-3)
    # x_v = 2L sin over one period of 1000 samples: |x_v| >= L on 2/3 of the period
    k = np.arange(1000) / 1000
    xv = jnp.asarray(2e-3 * np.sin(2 * np.pi * k))
    got = float(metric(opts, {("sp", "x_v"): xv}))
    assert got == pytest.approx(2 / 3, abs=2e-3)
    assert float(metric(opts, {("sp", "x_v"): 0.5 * xv})) == 2e-3  # the two peaks, = L
    assert float(metric(opts, {("sp", "x_v"): 0.4 * xv})) == 0.0
    with pytest.raises(pydantic.ValidationError, match="limit"):
        metric.options(model="sp", limit=0.0)


def test_growth_metric_needs_three_window_periods():
    with pytest.raises(pydantic.ValidationError, match="window_periods"):
        get_metric("growth_per_period").options(model="sp", window_periods=2)


@pytest.mark.parametrize("sigma_t", [-0.3, 0.05])
def test_growth_is_exact_for_a_periodic_part_plus_a_free_response(sigma_t):
    """e(t) = p(t) + exp(σt)·g(t) with p and g T-periodic: the period differences are
    Δ_k(t) = exp(σ(k−1)T)(exp(σT) − 1)·exp(σt)g(t), so log RMS(Δ_k) is linear in k with
    slope σT exactly. The engine's metric gives σT per period, the study's σ [1/s]."""
    periods, n, period = 10, 100, 0.1
    k = np.arange(periods * n) / n  # t/T
    forced = 1e-3 * np.sin(2 * np.pi * k) + 2e-4 * np.cos(6 * np.pi * k)
    free = 1e-4 * np.exp(sigma_t * k) * np.sin(2 * np.pi * 3 * k + 0.4)
    e, xd = jnp.asarray(forced + free), jnp.asarray(0.05 * np.sin(2 * np.pi * k))
    metric = get_metric("growth_per_period")
    per_period = float(metric(metric.options(model="sp", window_periods=periods),
                              {("sp", "tracking_error"): e, ("sp", "reference"): xd}))
    assert per_period == pytest.approx(sigma_t, rel=1e-9)
    per_second = float(tracking.window_growth(e, xd, periods, period=period))
    assert per_second == pytest.approx(sigma_t / period, rel=1e-9)


@pytest.mark.parametrize("stem", ["ch5_bulk_modulus", "ch5_large_displacement"])
def test_configs_use_the_study_window_and_the_valve_stroke(stem):
    """The configs and robustness.robustness_study share the time grid, the metric window and L,
    which is what makes their verdicts and robust ranges the same."""
    cfg = load_config(SWEEPS / f"{stem}.toml")
    spec = cfg.spec
    traj = "spline" if spec.parameters["reference.large_displacement"] else "sine"
    assert (spec.time.periods, spec.time.points_per_period,
            spec.time.metric_periods) == robustness.GRIDS[traj]
    kinds = {}
    for ms in spec.metrics:
        kinds.setdefault(ms.kind, []).append(ms)
    for model in ("sp", "fl", "pid"):
        assert any(ms.options.model == model for ms in kinds["fraction_at_limit"])
    for ms in kinds["fraction_at_limit"]:
        assert ms.options.output == "x_v" and ms.options.limit == robustness.SPOOL_STROKE
    for ms in kinds["growth_per_period"] + kinds["last_period_max_abs"]:
        assert ms.options.window_periods == spec.time.metric_periods
    ratios = np.asarray(spec.axes[0].values[0]) / robustness.NOMINAL_BULK_MODULUS
    np.testing.assert_allclose(ratios, np.geomspace(0.05, 10.0, 200), rtol=1e-13)
    assert set(spec.traces) >= {"tracking_error", "reference"}


def test_sweep_summary_reports_saturation_and_ranges():
    ratios = np.array([0.05, 0.07, 0.1, 1.0, 10.0])
    ok, stop = int(hj.Status.SUCCESS), int(hj.Status.OUT_OF_STROKE)
    res = {"singular_perturbation": {
        "status": np.array([stop, ok, ok, ok, ok]),
        "growth_rate": np.array([np.nan, -0.01, -0.2, -np.inf, -np.inf]),
        "max_error": np.array([np.nan, 5e-3, 9e-4, 7e-5, 7e-6]),
        "saturation_fraction": np.array([np.nan, 0.2, 0.0, 0.0, 0.0])}}
    s = robustness.sweep_summary(ratios, res)
    assert list(s["verdicts"]["singular_perturbation"]) == [0, 0, 1, 1, 1]
    assert s["robust_range_by_controller"]["singular_perturbation"] == [0.1, 10.0]
    assert s["saturation"]["singular_perturbation"] == {
        "ratio_min": 0.07, "ratio_max": 0.07, "points": 1, "max_fraction": 0.2,
        "mean_fraction": 0.2, "unmeasured": 1}
    assert robustness.marginal_bracket(ratios, s["verdicts"]["singular_perturbation"]) == (0.07, 0.1)


def _ch5_dataset(large_displacement=True, saturation=True, **parameters):
    """A synthetic Chapter 5 dataset of two controllers on 6 grid points; the traces
    differ per grid point (the error trace is (i + 1)·1e-4·t/T at point i)."""
    ratios = np.array([0.05, 0.08, 0.3, 0.9, 1.2, 10.0])
    ok = int(hj.Status.SUCCESS)
    phase = np.arange(11) / 10
    data = {"beta_ratio": ("beta", ratios)}
    for j, (m, err) in enumerate((("sp", [np.nan, 5e-3, 2e-3, 8e-4, 6e-4, 7e-5]),
                                  ("fl", [np.nan, 4e-3, 1e-3, 1e-5, 2e-5, 6e-4]))):
        data[f"status_{m}"] = ("beta", np.array([int(hj.Status.OUT_OF_STROKE)] + [ok] * 5,
                                                np.int8))
        data[f"growth_{m}"] = ("beta", np.array([np.nan, 0.02, -0.3, -np.inf, -np.inf,
                                                 -np.inf]))
        data[f"max_error_{m}"] = ("beta", np.array(err))
        data[f"ss_error_{m}"] = ("beta", 0.9 * np.array(err))
        if saturation:
            data[f"saturation_{m}"] = ("beta", np.array([np.nan, 0.1, 0, 0, 0, 0]))
        data[f"reference_{m}"] = (("beta", "phase"), np.tile(0.1 * np.sin(2 * np.pi * phase),
                                                            (6, 1)))
        data[f"tracking_error_{m}"] = (("beta", "phase"),
                                       (j + 1) * 1e-4 * np.outer(np.arange(1, 7), phase))
    spec = {"parameters": {"reference.large_displacement": large_displacement, **parameters}}
    return xr.Dataset(data, coords={"beta": ratios * robustness.NOMINAL_BULK_MODULUS,
                                    "phase": phase},
                      attrs={"hydrajax_spec": json.dumps(spec)})


def test_spline_analysis_reads_the_dataset_and_draws_the_trajectory(tmp_path):
    """The ch5_robustness analysis on a (synthetic) spline dataset: ranges, saturation
    and the nearest-β_nom errors from the arrays alone (no extra solve), and the
    trajectory/error figure from the last-period traces at the grid point nearest β_nom."""
    ds = _ch5_dataset()
    out = get_analysis("ch5_robustness")(ds)
    assert out["trajectory"] == "spline"
    # max error exactly 1 mm (FL at 0.3) is inside the bound (<=)
    assert out["robust_range_by_controller"] == {"singular_perturbation": [0.9, 10.0],
                                                 "feedback_linearising": [0.3, 10.0]}
    assert out["saturation"]["singular_perturbation"]["ratio_max"] == 0.08
    assert out["saturation"]["singular_perturbation"]["unmeasured"] == 1
    assert out["errors_near_nominal"] == {
        "beta_ratio": 0.9, "singular_perturbation": {"max_error": 8e-4, "ss_error": 0.9 * 8e-4},
        "feedback_linearising": {"max_error": 1e-5, "ss_error": 0.9 * 1e-5}}
    assert out["beta_marginal_grid_bracket_ratio"] == [0.08, 0.3]
    assert "on the sine" in out["note"]
    assert "beta_marginal_ratio" not in out and "max_error_nominal" not in out
    # the figure draws the traces of the grid point nearest β_nom (0.9, index 3)
    traces = nominal_traces(ds)
    assert traces["index"] == 3 and traces["beta_ratio"] == out["errors_near_nominal"]["beta_ratio"]
    np.testing.assert_array_equal(traces["phase"], ds["phase"].values)
    np.testing.assert_array_equal(traces["reference"], 0.1 * np.sin(2 * np.pi * ds["phase"].values))
    for j, c in enumerate(("singular_perturbation", "feedback_linearising")):
        np.testing.assert_allclose(traces["errors"][c], (j + 1) * 4e-4 * ds["phase"].values,
                                   rtol=1e-15)
    paths = trajectory_error_nominal(ds, tmp_path)
    assert sorted(p.name for p in paths) == ["trajectory_error_nominal.pdf",
                                             "trajectory_error_nominal.png"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert trajectory_error_nominal(ds.drop_vars(["tracking_error_sp", "tracking_error_fl"]),
                                    tmp_path / "none") == []


def test_analysis_notes_other_gains_and_unmeasured_saturation():
    """Gains other than Section 5.5's: the Routh–Hurwitz boundary at those gains and no
    extra solves; no saturation metric: the verdicts ignore saturation, and say so."""
    kp, kv = 2.0e4, 150.0
    ds = _ch5_dataset(large_displacement=False, saturation=False,
                      **{"controller.position_gain": kp, "controller.velocity_gain": kv})
    out = get_analysis("ch5_robustness")(ds)
    assert out["trajectory"] == "sine"
    assert "gains differ" in out["note"] and "max_error_nominal" not in out
    _, beta_star = routh_hurwitz_boundary(robustness.MASS, robustness.DAMPING,
                                          robustness.STIFFNESS, kp, kv, robustness.FORCE_GAIN)
    assert out["beta_marginal_ratio_analytic"] == pytest.approx(
        float(beta_star) / robustness.NOMINAL_BULK_MODULUS, rel=1e-14)
    assert out["beta_marginal_ratio_analytic"] != pytest.approx(0.0911, rel=1e-2)
    assert out["note_saturation"].startswith(
        "no saturation measured for singular_perturbation, feedback_linearising")
    assert out["saturation"] == {"singular_perturbation": {"points": 0, "unmeasured": 1},
                                 "feedback_linearising": {"points": 0, "unmeasured": 1}}
    # 0.08 saturates in the dataset above; unmeasured here, σ > 0 keeps it unstable
    assert out["robust_range_by_controller"]["singular_perturbation"] == [0.9, 10.0]
