"""The rate effects of the servovalve bench curves against an independent simulator
(``tests/independent_bench.py``: scipy BDF on the same port equations, brentq for the
steady pressures) and against closed forms."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import hydrajax as hj
from hydrajax.workflows.diagnosis.static import StaticBenchModel, first_order_lag
from hydrajax.workflows.fitting import leakage as lk

from independent_bench import blocked_port_curves, lagged, steady_pressures

K, X0, KL = 3.4e-6, 5e-4, 0.6  # m^3/(s Pa^0.5 A), A, 1: near the real bench's fit
PS = 2e7
DT = 0.01


def _valve():
    return hj.LeakyServovalve.symmetric(K, X0, KL)


def test_no_capacitance_is_the_steady_closed_form():
    # C = 0: every row at its steady pressures, eqs. (4.6), (4.8), (4.11), (4.12)
    x = np.linspace(-5e-3, 5e-3, 41)
    p, q = _valve().blocked_port_transient(x, hj.Supply(PS, 0.0), 0.0)
    np.testing.assert_allclose(q, hj.components.valves.servo.symmetric_internal_leakage(
        x, K, X0, KL, PS), rtol=1e-9)
    np.testing.assert_allclose(p[:, 0] - p[:, 1], hj.components.valves.servo
                               .symmetric_load_pressure(x, X0, KL, PS), atol=1e-2)
    for xi, pi in zip(x[::8], np.asarray(p)[::8]):
        np.testing.assert_allclose(pi, steady_pressures(xi, K, X0, KL, PS), atol=1e-2)


@pytest.mark.parametrize("rows", [400, 4000])
def test_capacitance_against_independent_stiff_solver(rows):
    # one sweep -5 -> +5 -> -5 mA; C gives a port time constant of ~100 rows near null
    # at 4000 rows (and ~10 at 400): BDF2 per row against scipy BDF at rtol 1e-10
    half = rows // 2
    x = np.r_[np.linspace(-5e-3, 5e-3, half), np.linspace(5e-3, -5e-3, rows - half)]
    C = 1e-12 * 4000 / rows * 0.1
    q_ref, pl_ref = blocked_port_curves(x, DT, K, X0, KL, C, PS)
    q0_ref, _ = blocked_port_curves(x, DT, K, X0, KL, 0.0, PS)
    p, q = _valve().blocked_port_transient(x, hj.Supply(PS, 0.0), C / DT)
    excess = np.max(np.abs(q_ref - q0_ref))
    assert excess > 0.05 * np.max(q0_ref)  # the compliance matters in this case
    # BDF2: second order in dt/tau; the error is a small part of the effect
    err = np.max(np.abs(np.asarray(q) - q_ref))
    assert err < (0.02 if rows == 400 else 0.002) * excess
    assert np.max(np.abs(np.asarray(p[:, 0] - p[:, 1]) - pl_ref)) < (
        2e-3 if rows == 400 else 2e-4) * PS


def test_lag_of_a_ramp_is_tau_behind():
    # tau y' = u - y on a ramp: y -> u - s tau (closed form); backward Euler has the
    # same steady offset exactly, and follows the exact solution to O(dt/tau)
    dt, tau, s = 0.01, 0.2, 3.0
    u = s * np.arange(2000) * dt
    y = np.asarray(first_order_lag(u, tau / dt))
    np.testing.assert_allclose(y[-100:], u[-100:] - s * tau, rtol=0, atol=1e-9)
    exact = lagged(u, dt, tau)
    np.testing.assert_allclose(exact[-100:], u[-100:] - s * tau, atol=1e-9)
    assert np.max(np.abs(y - exact)) < 2 * dt / tau * s * tau
    np.testing.assert_array_equal(np.asarray(first_order_lag(u, 0.0)), u)


def test_timed_baseline_equals_static_curves():
    # a curve with a time base and every rate effect off gives the static values
    m = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(K, X0, KL)), 4e-5, 3e-4, 1e-6)
    x = np.r_[np.linspace(-5e-3, 5e-3, 60), np.linspace(5e-3, -5e-3, 60)]
    d = np.sign(np.gradient(x))
    sup = hj.Supply(PS, 0.0)
    np.testing.assert_allclose(m.internal_leakage(x, d, sup, DT), m.internal_leakage(x, d, sup),
                               rtol=1e-9)
    np.testing.assert_allclose(m.load_pressure(x, d, sup, DT), m.load_pressure(x, d, sup),
                               atol=1e-2)
    np.testing.assert_allclose(m.control_flow(x, d, 7e6, DT), m.control_flow(x, d, 7e6),
                               rtol=1e-12)


def test_capacitance_gradient_against_finite_differences():
    x = np.linspace(-3e-3, 3e-3, 300)
    sup = hj.Supply(PS, 0.0)
    valve = _valve()

    def peak(c):
        return jnp.sum(valve.blocked_port_transient(x, sup, c)[1])

    c0 = 2e-11
    g = jax.grad(peak)(c0)
    h = 1e-3 * c0
    fd = (peak(c0 + h) - peak(c0 - h)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-4)
    # at C = 0 (the effect off, where the score test reads it) the derivative is finite
    assert np.isfinite(float(jax.grad(peak)(0.0))) and float(jax.grad(peak)(0.0)) != 0.0


# --- diagnosis on curves of the independent simulator --------------------------------

GPM = 6.30901964e-05
PSI = 6894.757293168
SIGMA = {"leakage": 0.005 * GPM, "pressure_gain": 30 * PSI, "flow_gain": 0.02 * GPM}


def _cycle(amplitude, rows):
    half = rows // 2
    return np.r_[np.linspace(-amplitude, amplitude, half),
                 np.linspace(amplitude, -amplitude, rows - half)]


def _independent_bench(C, seed, rows=300):
    """Five curves, every row logged at 1/DT: full-range leakage and pressure gain, and
    two +-5 mA leakage sweeps (all blocked ports, compliance C), and the flow gain (ports
    joined, P_1 = P_2 = dP/2: Q_L = K sqrt(dP/2) (a(x) - a(-x)), bench sign -1)."""
    from hydrajax.workflows.fitting.bench import BenchCurveData
    from independent_bench import opening

    rng = np.random.default_rng(seed)
    curves = {}
    # the full-range curves at 0.033 mA per row, the +-5 mA sweeps at 0.067 and 0.017:
    # every curve crosses null over many rows, as on the bench (0.002-0.01 mA per row)
    for name, amp, n in (("leakage", 25e-3, 10 * rows), ("pressure_gain", 25e-3, 10 * rows),
                         ("leakage_fast", 5e-3, rows), ("leakage_slow", 5e-3, 4 * rows)):
        kind = "pressure_gain" if name == "pressure_gain" else "leakage"
        x = _cycle(amp, n)
        q, pl = blocked_port_curves(x, DT, K, X0, KL, C, PS)
        y = (pl if kind == "pressure_gain" else q) + SIGMA[kind] * rng.standard_normal(n)
        curves[name] = BenchCurveData(kind, x, y, SIGMA[kind], PS, 1.0, name, DT)
    x = _cycle(25e-3, rows)
    dp = 7e6
    q = -K * np.sqrt(dp / 2) * (opening(x, X0, KL) - opening(-x, X0, KL))
    curves["flow_gain"] = BenchCurveData("flow_gain", x, q + SIGMA["flow_gain"] *
                                         rng.standard_normal(rows), SIGMA["flow_gain"], dp,
                                         -1.0, "flow_gain", DT)
    return curves


def _diagnose(curves, **kw):
    from hydrajax.workflows.diagnosis.static import diagnose_static
    return diagnose_static(curves, 25e-3, start=(3.3e-6, 4.5e-4, 0.7), **kw)


@pytest.mark.expensive
def test_port_capacitance_is_named_and_recovered():
    # C = 1e-13 m^3/Pa: on the fast sweep (0.067 mA per row) the port lag shifts the
    # leakage peak by ~0.5 mA; held out whole, the slow sweep confirms it
    C = 1e-13
    rep = _diagnose(_independent_bench(C, 0), holdout_curve="leakage_slow",
                    effects=["port_capacitance", "input_lag", "flow_meter_lag"])
    assert rep["effects"] == ["port_capacitance"], rep["ranking"]
    est = rep["parameters"]["port_capacitance.C"]
    assert abs(est["value"] - C) < 5 * est["standard_error"] + 0.05 * C
    assert rep["channel_gap_before"]["leakage_fast"] > 3.0
    for name in ("leakage_fast", "leakage_slow"):
        assert rep["channel_gap_after"][name] < 1.3
    assert rep["holdout_curve"] == "leakage_slow"


@pytest.mark.expensive
def test_no_rate_effect_on_static_valve_curves():
    rep = _diagnose(_independent_bench(0.0, 1), holdout_curve="leakage_slow",
                    effects=["port_capacitance", "input_lag", "flow_meter_lag"])
    assert rep["effects"] == []
    assert rep["gap_after"] < 1.3


def test_bench_figure_has_a_column_per_curve(tmp_path):
    # five curves, two of them extra leakage sweeps named by their files
    from hydrajax.faces.figures.diagnosis import bench_figures
    curves = _independent_bench(2e-13, 3, rows=40)
    m = StaticBenchModel(lk.symmetric_model(lk.LeakageParameters(K, X0, KL)),
                         port_capacitance=2e-13)
    bench_figures(tmp_path, curves, {"models": {"baseline": m, "final": m},
                                     "effects": ["port_capacitance"], "where": []})
    import matplotlib.image
    img = matplotlib.image.imread(tmp_path / "bench_diagnosis.png")
    assert img.shape[1] > 2.5 * img.shape[0]  # 5 columns of panels over 2 rows
