"""Chapter 3 accuracy study: Table 3.1 sets (ω_h, ζ_h of eq. 3.9), invariance
of the error at fixed ζ_h (exact with constant volumes, Section 3.3), growth of
e_∞ with frequency, the low-frequency limit, agreement of the two volume forms
where the piston travel is small, and the centring of the start.

One coarse sweep of the shipped configuration (sweeps/ch3_accuracy.toml, cut
to one valve and three frequencies), compiled once for the module."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from hydrajax.faces.config import load_config
from hydrajax.workflows.valve_accuracy import accuracy_summary, crossing, interpolate_log, invariance_spread
from hydrajax.workflows.sweep import TimeGrid, plan_sweep, run_sweep
from hydrajax.workflows.sweep.models import get_model

CONFIG = Path(__file__).resolve().parents[1] / "sweeps" / "ch3_accuracy.toml"
RATIOS = (0.02, 0.1, 0.5)

# Nominal Section 3.4 values, for the closed forms below.
A, VT, BETA, M, RIP, KC = 5.8e-4, 40e-6, 6.1e8, 20.0, 1.8e-11, 1.9e-12


@pytest.fixture(scope="module")
def loaded():
    return load_config(CONFIG)


@pytest.fixture(scope="module")
def coarse(loaded):
    spec = loaded.spec
    axes = []
    for ax in spec.axes:
        if ax.name == "lap":
            ax = dataclasses.replace(ax, values=(ax.values[0][:1],), labels=ax.labels[:1])
        elif ax.name == "f_over_fh":
            ax = dataclasses.replace(ax, values=(RATIOS,))
        axes.append(ax)
    spec = dataclasses.replace(spec, axes=tuple(axes), time=TimeGrid(6, 100, 2))
    plan = plan_sweep(spec, chunk_size=15)
    assert plan.n_chunks == 1
    return run_sweep(plan).dataset


def _set_params(loaded, j):
    spec = loaded.spec
    p = dict(spec.parameters)
    ax = spec.axes[0]
    for path, vals in zip(ax.paths, ax.values):
        p[path] = vals[j]
    p["valve.lap"] = 1e-3
    p["input.frequency_ratio"] = 0.5
    return p


def test_table_3_1_natural_frequency_and_damping(loaded):
    """ω_h, ζ_h of eq. (3.9) for the five sets: Table 3.1 gives 160/1600/160/16/16 Hz
    and 0.6 (rounded); closed form for the nominal set: 2A√(β/(m V_t)), (R_ip+K_c)/A·√(βm/V_t)."""
    builder = get_model("ch3_full")
    table = [160.0, 1600.0, 160.0, 16.0, 16.0]
    fh_nominal = 2 * A * math.sqrt(BETA / (M * VT)) / (2 * math.pi)
    zeta_nominal = (RIP + KC) / A * math.sqrt(BETA * M / VT)
    assert loaded.spec.axes[0].labels[0] == "1 nominal"
    for j, thesis in enumerate(table):
        d = builder.derived(_set_params(loaded, j))
        fh = float(d["omega_h"][0]) / (2 * math.pi)
        assert fh == pytest.approx(float(d["natural_frequency"][0]), rel=1e-12)
        assert fh == pytest.approx(thesis, rel=0.01)  # the thesis rounds 161.2 Hz to 160
        assert fh == pytest.approx(fh_nominal * thesis / 160.0, rel=1e-9)
        assert float(d["zeta_h"][0]) == pytest.approx(zeta_nominal, rel=1e-9)
        assert float(d["zeta_h"][0]) == pytest.approx(0.6, abs=0.005)


def test_quasi_static_travel_closed_form(loaded):
    """D = ∫_0^{T/2} Q_L(x_v, P_L=0)/A dt; zero lap: (g/(Aω))·2[A_v(1 − cos θ1) + L(π/2 − θ1)],
    sin θ1 = L/A_v (the spool saturates at L)."""
    p = _set_params(loaded, 0)
    p["valve.lap"] = 0.0
    builder = get_model("ch3_full")
    d = float(builder.quasi_static_travel(p))
    av, ell = p["input.amplitude"], p["valve.spool_stroke"]
    g = p["valve.flow_coefficient"] * math.sqrt((p["supply.supply_pressure"] - p["supply.return_pressure"]) / 2)
    w = 2 * math.pi * float(builder.excitation_frequency(p))
    t1 = math.asin(ell / av)
    expected = g / (A * w) * 2 * (av * (1 - math.cos(t1)) + ell * (math.pi / 2 - t1))
    assert d == pytest.approx(expected, rel=1e-5)
    # the centred start is −D/2, clipped to the stroke
    p["initial.centred"] = True
    assert float(builder.initial_position(p)) == pytest.approx(-expected / 2, rel=1e-5)
    p["input.frequency_ratio"] = 1e-3
    assert float(builder.initial_position(p)) == pytest.approx(-p["cylinder.stroke"] / 2)


def test_all_constant_volume_scenarios_succeed(coarse):
    assert (coarse["status_nonlinear_cv"].values == 0).all()
    assert (coarse["status_simplified"].values == 0).all()
    assert np.nanmax(coarse["periodicity_e_inf_cv"].values) < 1e-2


def test_invariance_constant_volume(coarse):
    """Constant volumes (3.6): e depends on f/f_h and ζ_h only, so the five sets agree
    to solver accuracy; with variable volumes sets 2 and 4 differ (their chamber-volume
    swing per ω_h differs tenfold), which the spread must show."""
    cv = invariance_spread(coarse, ("e_inf_cv", "e_2_cv"))
    assert cv["max"] < 1e-3
    assert cv["per_metric"]["e_inf_cv"]["points"] == len(RATIOS)
    var = invariance_spread(coarse, ("e_inf",))
    assert var["max"] > 10 * cv["max"]


def test_e_inf_grows_with_frequency(coarse):
    for s in coarse["set"].values:
        e = coarse["e_inf_cv"].sel(set=s).isel(lap=0).values
        assert np.all(np.diff(e) > 0), (s, e)
    e = coarse["e_inf_cv"].sel(set="1 nominal").isel(lap=0).values
    assert e[-1] > 0.1 > e[0]  # past the thesis bound at f_h/2, well inside at 0.02 f_h


def test_low_frequency_limit_models_agree(coarse):
    """At f = 0.02 f_h compressibility is negligible: both models agree to < 1 %."""
    nominal = coarse.sel(set="1 nominal").isel(lap=0)
    assert float(nominal["e_inf_cv"].sel(f_over_fh=0.02)) < 0.01
    assert float(nominal["e_2_cv"].sel(f_over_fh=0.02)) < 0.01
    small = coarse.sel(set="2 m/10, 10β").isel(lap=0)  # stays in the stroke
    assert int(small["status_nonlinear"].sel(f_over_fh=0.02)) == 0
    assert float(small["e_inf"].sel(f_over_fh=0.02)) < 0.01


def test_volume_variants_agree_where_stroke_use_is_small(coarse):
    """Set 2 (ω_h ten times nominal) moves the piston little: V_i ≈ V_t/2 and (3.4) ≈ (3.6).
    Set 4 (same V_t, ω_h/10) swings the chamber volumes ten times more: they differ."""
    s2 = coarse.sel(set="2 m/10, 10β").isel(lap=0)
    for r in RATIOS:
        a, b = float(s2["e_inf"].sel(f_over_fh=r)), float(s2["e_inf_cv"].sel(f_over_fh=r))
        assert abs(a - b) / b < 0.01, (r, a, b)
    assert float(s2["stroke_use"].sel(f_over_fh=0.5)) < 0.01
    s4 = coarse.sel(set="4 10m, β/10").isel(lap=0).sel(f_over_fh=0.5)
    assert int(s4["status_nonlinear"]) == 0
    assert abs(float(s4["e_inf"]) - float(s4["e_inf_cv"])) / float(s4["e_inf_cv"]) > 0.03


def test_out_of_stroke_is_flagged_not_kept(coarse):
    """Set 4 at 0.02 f_h would travel far beyond ±S/2: status out_of_stroke, metric NaN."""
    s4 = coarse.sel(set="4 10m, β/10").isel(lap=0).sel(f_over_fh=0.02)
    assert float(s4["stroke_use"]) > 1
    assert int(s4["status_nonlinear"]) != 0 and np.isnan(float(s4["e_inf"]))
    assert int(s4["status_nonlinear_cv"]) == 0 and np.isfinite(float(s4["e_inf_cv"]))


def test_summary_keys(coarse):
    s = accuracy_summary(coarse)
    for key in ("invariance_max_rel_spread", "invariance_max_rel_spread_constant_volume",
                "e_inf_at_third", "e_2_at_third", "f_ratio_at_10pct", "curves"):
        assert key in s
    lap = str(coarse["lap"].values[0])
    # 1/3 lies between the grid points 0.1 and 0.5: log-linear interpolation of e_inf
    e = coarse["e_inf"].sel(set="1 nominal", lap=lap).values
    t = math.log((1 / 3) / 0.1) / math.log(0.5 / 0.1)
    assert s["e_inf_at_third"][lap] == pytest.approx(e[1] + t * (e[2] - e[1]), rel=1e-12)
    assert s["curves"]["f_over_fh"] == list(RATIOS)
    assert s["sets"]["2 m/10, 10β"]["f_h_Hz"] == pytest.approx(10 * s["sets"]["1 nominal"]["f_h_Hz"])


def test_crossing_and_interpolation_closed_forms():
    x = np.array([0.1, 0.2, 0.4, 0.8])
    y = 0.05 + 0.1 * np.log2(x / 0.1)  # linear in log x: 0.05, 0.15, 0.25, 0.35
    c = crossing(x, y, 0.10)
    assert c["status"] == "crossed" and c["f_over_fh"] == pytest.approx(0.1 * 2 ** 0.5, rel=1e-12)
    assert interpolate_log(x, y, 0.3) == pytest.approx(0.05 + 0.1 * math.log2(3), rel=1e-12)
    assert crossing(x, y, 1.0) == {"f_over_fh": 0.8, "status": "never_exceeded"}
    assert crossing(x, y, 0.01)["status"] == "exceeded_at_lowest"
    assert math.isnan(interpolate_log(x, y, 0.05))
