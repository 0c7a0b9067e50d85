"""Unified proportional valve (eqs. 2.1–2.5), saturation (2.3), piecewise-linear
valve (2.12/3.3) and the orifice law."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings, strategies as st

import hydrajax as hj
from hydrajax.components import orifice_pressure_factor, saturation

L = 0.01
SUPPLY = hj.Supply(1.6e7, 3.7e5)


@pytest.mark.parametrize("lap", [0.002, 0.0, -0.002])
def test_saturation_branches(lap):
    # eq. (2.3): 0 for x <= -ε, x + ε between, L for x >= L - ε
    assert saturation(-lap - 1e-4, lap, L) == 0.0
    assert saturation(-lap, lap, L) == 0.0
    x = 0.5 * (L - 2 * lap)
    assert float(saturation(x, lap, L)) == pytest.approx(x + lap, rel=1e-15)
    assert saturation(L - lap, lap, L) == L
    assert saturation(L - lap + 1e-4, lap, L) == L


def test_critical_centre_reduces_to_classical_orifice():
    # Section 2.2: with ε = 0, P_S > P_1 > P_R only one land of a port is open
    valve = hj.UnifiedProportionalValve.symmetric(1e-5, L, 0.0)
    p = jnp.array([9e6, 5e6])
    for x in (0.003, -0.004):
        q1, q2 = valve.port_flows(x, p, SUPPLY)
        if x >= 0:
            assert float(q1) == pytest.approx(1e-5 * np.sqrt(1.6e7 - 9e6) * x, rel=1e-14)
            assert float(q2) == pytest.approx(1e-5 * np.sqrt(5e6 - 3.7e5) * x, rel=1e-14)
        else:
            assert float(q1) == pytest.approx(1e-5 * np.sqrt(9e6 - 3.7e5) * x, rel=1e-14)
            assert float(q2) == pytest.approx(1e-5 * np.sqrt(1.6e7 - 5e6) * x, rel=1e-14)


def test_each_land_has_its_own_lap():
    base = hj.UnifiedProportionalValve(1e-5, L, jnp.array([1e-3, 1e-3]), jnp.array([1e-3, 1e-3]))
    p = jnp.array([8e6, 7e6])
    ref_s, ref_r = base.land_flows(2e-4, p, SUPPLY)
    for which in ("supply_laps", "return_laps"):
        for i in range(2):
            laps = getattr(base, which).at[i].set(2e-3)
            changed = hj.UnifiedProportionalValve(
                1e-5, L, laps if which == "supply_laps" else base.supply_laps,
                laps if which == "return_laps" else base.return_laps)
            q_s, q_r = changed.land_flows(2e-4, p, SUPPLY)
            moved = np.concatenate([np.asarray(q_s != ref_s), np.asarray(q_r != ref_r)])
            expected = np.zeros(4, bool)
            expected[(0 if which == "supply_laps" else 2) + i] = True
            np.testing.assert_array_equal(moved, expected)


def test_flow_reversal():
    valve = hj.UnifiedProportionalValve.symmetric(1e-5, L, 0.0)
    q1, _ = valve.port_flows(0.005, jnp.array([1.7e7, 5e6]), SUPPLY)  # P_1 > P_S
    assert float(q1) == pytest.approx(-1e-5 * np.sqrt(1e6) * 0.005, rel=1e-14)


valid_laps = st.floats(-0.5, 0.5)
spool = st.floats(-1.4, 1.4)


@settings(max_examples=60, deadline=None)
@given(lap_1=valid_laps, lap_2=valid_laps, x=spool, load=st.floats(-0.95, 0.95))
def test_unified_equals_piecewise_linear_under_assumptions(lap_1, lap_2, x, load):
    # Section 2.4: for a matched spool with P_1 + P_2 = P_S + P_R the unified model
    # gives Q_1 = Q_2 = m_1 u(x, ε_1) − m_2 u(−x, ε_2), eq. (2.12)
    valve = hj.UnifiedProportionalValve.matched(1e-5, L, lap_1 * L, lap_2 * L)
    simple = hj.PiecewiseLinearValve.from_unified(valve)
    dp = SUPPLY.pressure_difference
    p_l = load * dp
    mid = 1.6e7 + 3.7e5
    p = jnp.array([(mid + p_l) / 2, (mid - p_l) / 2])
    q1, q2 = valve.port_flows(x * L, p, SUPPLY)
    q = simple.load_flow(x * L, p_l, SUPPLY)
    scale = 1e-5 * np.sqrt(dp) * L
    assert abs(q1 - q2) <= 1e-12 * scale
    assert abs(q1 - q) <= 1e-12 * scale


@settings(max_examples=25, deadline=None)
@given(lap=st.floats(0.05, 0.5), x=st.floats(-0.04, 0.04), load=st.floats(-0.9, 0.9))
def test_equal_port_flows_force_pressure_sum(lap, x, load):
    # eq. (2.10): in the open (underlapped) region, Q_1 = Q_2 at a given P_L
    # holds only with P_1 + P_2 = P_S + P_R. Solve for P_1 numerically.
    valve = hj.UnifiedProportionalValve.symmetric(1e-5, L, lap * L)
    p_l = load * SUPPLY.pressure_difference

    def mismatch(p1):
        q1, q2 = valve.port_flows(x * L, jnp.array([p1, p1 - p_l]), SUPPLY)
        return float(q1 - q2)

    lo, hi = 3.7e5 + max(p_l, 0) + 1.0, 1.6e7 + min(p_l, 0) - 1.0
    p1 = scipy.optimize.brentq(mismatch, lo, hi, xtol=1e-6, rtol=1e-15)
    assert p1 + (p1 - p_l) == pytest.approx(1.6e7 + 3.7e5, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(alpha=st.floats(1e-7, 1e-4), ps=st.floats(1e6, 4e7), pr_frac=st.floats(0, 0.5),
       load=st.floats(-1, 1))
def test_flow_gain_bounds(alpha, ps, pr_frac, load):
    supply = hj.Supply(ps, pr_frac * ps)
    valve = hj.PiecewiseLinearValve(alpha, L, 0.2 * L, 0.2 * L)
    p_l = load * supply.pressure_difference
    kq = valve.flow_gain(p_l, supply)
    low, high = valve.flow_gain_bounds(supply)
    assert low * (1 - 1e-12) <= kq <= high * (1 + 1e-12)
    # K_q is the slope of Q in the underlap region: compare with autodiff
    slope = jax.grad(valve.load_flow)(0.0, p_l, supply)
    assert float(slope) == pytest.approx(float(kq), rel=1e-12)


def test_flow_gain_bounds_attained():
    valve = hj.PiecewiseLinearValve(1e-5, L, 0.1 * L, 0.1 * L)
    low, high = valve.flow_gain_bounds(SUPPLY)
    dp = SUPPLY.pressure_difference
    assert float(valve.flow_gain(dp, SUPPLY)) == pytest.approx(float(low), rel=1e-14)
    assert float(valve.flow_gain(0.0, SUPPLY)) == pytest.approx(float(high), rel=1e-14)


def test_overlapped_deadzone_has_no_flow():
    valve = hj.PiecewiseLinearValve(1e-5, L, -0.1 * L, -0.1 * L)
    for x in np.linspace(-0.999e-3, 0.999e-3, 7):
        assert valve.load_flow(x, 1e6, SUPPLY) == 0.0


def test_from_unified_rejects_unmatched_spool():
    valve = hj.UnifiedProportionalValve(1e-5, L, jnp.array([1e-3, 1e-3]), jnp.array([2e-3, 1e-3]))
    with pytest.raises(ValueError, match="not matched"):
        hj.PiecewiseLinearValve.from_unified(valve)


def test_laminar_transition_limits():
    pt = 1e4
    big = 1e8
    assert float(orifice_pressure_factor(big, pt)) == pytest.approx(np.sqrt(big), rel=1e-7)
    assert float(orifice_pressure_factor(-big, pt)) == pytest.approx(-np.sqrt(big), rel=1e-7)
    slope = jax.grad(orifice_pressure_factor)(0.0, pt)
    assert float(slope) == pytest.approx(1 / np.sqrt(pt), rel=1e-12)
    # p_t = 0 is the exact law, with a finite derivative at exactly zero
    assert orifice_pressure_factor(4.0, 0.0) == 2.0
    assert jnp.isfinite(jax.grad(orifice_pressure_factor)(0.0, 0.0))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(flow_coefficient=-1e-5, spool_stroke=L, lap=0.0),
         r"UnifiedProportionalValve\(flow_coefficient=-1e-05\): flow_coefficient \[m\^2.5/kg\^0.5\] must be > 0"),
        (dict(flow_coefficient=1e-5, spool_stroke=0.0, lap=0.0),
         r"UnifiedProportionalValve\(spool_stroke=0\): spool_stroke \[m\] must be > 0"),
        (dict(flow_coefficient=1e-5, spool_stroke=L, lap=0.02),
         r"supply_laps \[m\] must be of magnitude < spool_stroke = 0.01 m"),
        (dict(flow_coefficient=float("nan"), spool_stroke=L, lap=0.0),
         r"flow_coefficient \[m\^2.5/kg\^0.5\] must be finite"),
    ],
)
def test_bad_valve_parameters(kwargs, message):
    with pytest.raises(hj.ParameterError, match=message):
        hj.UnifiedProportionalValve.symmetric(**kwargs)


def test_bad_supply():
    with pytest.raises(hj.ParameterError,
                       match=r"Supply\(supply_pressure=1e\+06\): supply_pressure \[Pa\] must be > return_pressure=2000000.0 Pa"):
        hj.Supply(1e6, 2e6)
