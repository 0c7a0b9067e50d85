"""Servovalve with internal leakage (thesis Ch. 4): eqs. 4.4–4.16.

Expected values come from an independent transcription of the thesis's port
equations (4.4)–(4.5) in plain numpy, from scipy's brentq on those equations,
from closed-form limits, and from hand arithmetic.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq

import hydrajax as hj
from hydrajax import ParameterError
from hydrajax.components.valves import (
    LOAD_PRESSURE_RATIO_RANGE,
    LeakageParameters,
    LeakyServovalve,
    identify_from_manufacturer_data,
    leakage_gain_from_load_pressure,
    load_pressure_at_null_opening,
    null_opening_from_leakage,
    rated_flow_gain,
    symmetric_internal_leakage,
    symmetric_load_pressure,
    synthetic_manufacturer_data,
)
from hydrajax.kernel import SolverSettings

PS, PR = 2.1e7, 4.0e5
SUPPLY = hj.Supply(PS, PR)
X0 = 8.0e-5
# Asymmetric per-port parameters, thesis port notation.
KP = {"1S": 1.4e-5, "1R": 1.1e-5, "2S": 1.7e-5, "2R": 1.25e-5}
kP = {"1S": 0.2, "1R": 0.55, "2S": 0.35, "2R": 0.9}

# Thesis Section 4.5 (x is the input current in A).
THESIS = LeakageParameters(1.46e-5, 8.28e-5, 0.293)
THESIS_DP = 137.9e5
RATED_CURRENT = 0.025


def asymmetric_valve():
    return LeakyServovalve(
        supply_coefficients=jnp.array([KP["1S"], KP["2S"]]),
        return_coefficients=jnp.array([KP["1R"], KP["2R"]]),
        null_opening=X0,
        supply_leakage_gains=jnp.array([kP["1S"], kP["2S"]]),
        return_leakage_gains=jnp.array([kP["1R"], kP["2R"]]),
    )


# --- independent transcription of eqs. (4.4)–(4.5) --------------------------------

def _sqrt(dp):
    return np.sign(dp) * np.sqrt(abs(dp))


def ref_q1s(x, p1):
    a = X0 + x if x >= 0 else X0**2 / (X0 - kP["1S"] * x)
    return KP["1S"] * _sqrt(PS - p1) * a          # (4.4a)


def ref_q1r(x, p1):
    a = X0**2 / (X0 + kP["1R"] * x) if x >= 0 else X0 - x
    return KP["1R"] * _sqrt(p1 - PR) * a          # (4.4b)


def ref_q2s(x, p2):
    a = X0**2 / (X0 + kP["2S"] * x) if x >= 0 else X0 - x
    return KP["2S"] * _sqrt(PS - p2) * a          # (4.5a)


def ref_q2r(x, p2):
    a = X0 + x if x >= 0 else X0**2 / (X0 - kP["2R"] * x)
    return KP["2R"] * _sqrt(p2 - PR) * a          # (4.5b)


# Thesis's printed blocked-port relations (4.6)–(4.10), transcribed as written.
def thesis_f(x):
    r = x / X0
    if x >= 0:
        f1 = (KP["1S"] / KP["1R"]) ** 2 * ((1 + r) * (1 + kP["1R"] * r)) ** 2    # (4.7a)
        f2 = (KP["2R"] / KP["2S"]) ** 2 * ((1 + r) * (1 + kP["2S"] * r)) ** 2    # (4.9a)
    else:
        f1 = (KP["1R"] / KP["1S"]) ** 2 * ((1 - r) * (1 - kP["1S"] * r)) ** 2    # (4.7b)
        f2 = (KP["2S"] / KP["2R"]) ** 2 * ((1 - r) * (1 - kP["2R"] * r)) ** 2    # (4.9b)
    return f1, f2


def thesis_blocked(x):
    f1, f2 = thesis_f(x)
    if x >= 0:
        p1 = (f1 * PS + PR) / (1 + f1)                                            # (4.6)
        p2 = (PS + f2 * PR) / (1 + f2)                                            # (4.8)
        q1 = KP["1S"] * np.sqrt(PS - PR) * (X0 + x) / np.sqrt(1 + f1)             # (4.10a)
        q2 = KP["2R"] * np.sqrt(PS - PR) * (X0 + x) / np.sqrt(1 + f2)             # (4.10b)
    else:
        p1 = (PS + f1 * PR) / (1 + f1)
        p2 = (f2 * PS + PR) / (1 + f2)
        q1 = KP["1R"] * np.sqrt(PS - PR) * (X0 - x) / np.sqrt(1 + f1)
        q2 = KP["2S"] * np.sqrt(PS - PR) * (X0 - x) / np.sqrt(1 + f2)
    return p1, p2, q1, q2


X_GRID = X0 * np.array([-20.0, -5.0, -2.0, -1.0, -0.3, -0.01, 0.0, 0.01, 0.3, 1.0, 2.0, 5.0, 20.0])


@pytest.fixture(scope="module")
def valve():
    return asymmetric_valve()


@pytest.fixture(scope="module")
def brentq_roots():
    """P_1, P_2 with Q_iS = Q_iR (blocked ports), solved on the transcription."""
    roots = []
    for x in X_GRID:
        p1 = brentq(lambda p: ref_q1s(x, p) - ref_q1r(x, p), PR, PS, xtol=1e-9, rtol=1e-15)
        p2 = brentq(lambda p: ref_q2s(x, p) - ref_q2r(x, p), PR, PS, xtol=1e-9, rtol=1e-15)
        roots.append((p1, p2))
    return np.array(roots)


# --- eqs. (4.4)–(4.5) -------------------------------------------------------------

def test_land_flows_match_thesis_port_equations(valve):
    rng = np.random.default_rng(0)
    for x in X_GRID:
        p = rng.uniform(PR, PS, size=2)
        q_s, q_r = valve.land_flows(x, jnp.asarray(p), SUPPLY)
        expected_s = [ref_q1s(x, p[0]), ref_q2s(x, p[1])]
        expected_r = [ref_q1r(x, p[0]), ref_q2r(x, p[1])]
        np.testing.assert_allclose(q_s, expected_s, rtol=1e-13)
        np.testing.assert_allclose(q_r, expected_r, rtol=1e-13)
        # Port convention (4.2): Q_1 = Q_1S − Q_1R, Q_2 = Q_2R − Q_2S.
        q1, q2 = valve.port_flows(x, jnp.asarray(p), SUPPLY)
        np.testing.assert_allclose([q1, q2], [expected_s[0] - expected_r[0],
                                              expected_r[1] - expected_s[1]], rtol=1e-12)


def test_every_land_flow_is_continuous_at_null(valve):
    p = jnp.array([1.3e7, 0.7e7])
    dps = np.array([[PS - 1.3e7, PS - 0.7e7], [1.3e7 - PR, 0.7e7 - PR]])
    at_null = np.array([[KP["1S"], KP["2S"]], [KP["1R"], KP["2R"]]]) * np.sqrt(dps) * X0
    np.testing.assert_allclose(np.stack(valve.land_flows(0.0, p, SUPPLY)), at_null, rtol=1e-14)
    for h in (1e-6 * X0, 1e-10 * X0):
        left = np.stack(valve.land_flows(-h, p, SUPPLY))
        right = np.stack(valve.land_flows(h, p, SUPPLY))
        # One-sided slopes are at most max(1, k)·Q(0)/x0, so the jump is O(h).
        for side in (left, right):
            np.testing.assert_allclose(side, at_null, rtol=2 * h / X0)


def test_blocked_leakage_and_load_pressure_are_continuous_at_null(valve):
    qs0 = valve.internal_leakage(0.0, SUPPLY)
    pl0 = valve.blocked_load_pressure(0.0, SUPPLY)
    h = 1e-9 * X0
    for x in (-h, h):
        np.testing.assert_allclose(valve.internal_leakage(x, SUPPLY), qs0, rtol=1e-8)
        assert abs(valve.blocked_load_pressure(x, SUPPLY) - pl0) < 1e-7 * (PS - PR)
    # Away from null the curves do move: the test above can fail.
    assert abs(valve.blocked_load_pressure(0.1 * X0, SUPPLY) - pl0) > 1e-3 * (PS - PR)


# --- eqs. (4.6)–(4.12) -------------------------------------------------------------

def test_blocked_port_pressures_solve_the_port_equations(valve, brentq_roots):
    for x, (p1, p2) in zip(X_GRID, brentq_roots):
        got = np.asarray(valve.blocked_port_pressures(x, SUPPLY))
        np.testing.assert_allclose(got, [p1, p2], rtol=0, atol=1e-6)
        np.testing.assert_allclose(valve.blocked_load_pressure(x, SUPPLY), p1 - p2, atol=1e-6)


def test_thesis_printed_blocked_port_relations(brentq_roots):
    """(4.6)–(4.10) as printed (with f_1n, f_2p the inverse ratios) solve the ports."""
    for x, (p1, p2) in zip(X_GRID, brentq_roots):
        t1, t2, q1, q2 = thesis_blocked(x)
        np.testing.assert_allclose([t1, t2], [p1, p2], rtol=0, atol=1e-6)
        np.testing.assert_allclose([q1, q2], [ref_q1s(x, p1), ref_q2s(x, p2)], rtol=1e-8)


def test_internal_leakage_is_supply_flow_at_the_blocked_pressures(valve, brentq_roots):
    for x, (p1, p2) in zip(X_GRID, brentq_roots):
        expected = ref_q1s(x, p1) + ref_q2s(x, p2)                              # (4.3a)
        np.testing.assert_allclose(valve.internal_leakage(x, SUPPLY), expected, rtol=1e-8)
        # Blocked ports: what enters from supply leaves to return.
        q_s, q_r = valve.supply_and_return_flows(x, jnp.array([p1, p2]), SUPPLY)
        np.testing.assert_allclose(q_s, q_r, rtol=1e-8)


@pytest.mark.parametrize("k", [0.0, 0.293, 4.0])
def test_symmetric_closed_forms_match_general_per_port_relations(k):
    K, x0 = 1.46e-5, 8.28e-5
    matched = LeakyServovalve.symmetric(K, x0, k)
    xs = x0 * np.linspace(-30.0, 30.0, 41)
    dp = SUPPLY.pressure_difference
    general_q = jax.vmap(lambda x: matched.internal_leakage(x, SUPPLY))(xs)
    general_p = jax.vmap(lambda x: matched.blocked_load_pressure(x, SUPPLY))(xs)
    np.testing.assert_allclose(symmetric_internal_leakage(xs, K, x0, k, dp), general_q, rtol=1e-12)
    np.testing.assert_allclose(symmetric_load_pressure(xs, x0, k, dp), general_p,
                               rtol=1e-12, atol=1e-6)


def test_symmetric_closed_forms_special_values():
    K, x0, k = THESIS
    dp = THESIS_DP
    # (4.11) at null: f(0) = 1 → √2 K √ΔP x0; (4.12) at null: 0.
    np.testing.assert_allclose(symmetric_internal_leakage(0.0, K, x0, k, dp),
                               np.sqrt(2) * K * np.sqrt(dp) * x0, rtol=1e-15)
    assert symmetric_load_pressure(0.0, x0, k, dp) == 0.0
    # Far from null the load pressure saturates at ±ΔP and leakage falls like 1/|x|:
    # Q_S → 2K√ΔP x0²/(k|x|) (the leakage land's opening).
    x = 1e4 * x0
    np.testing.assert_allclose(symmetric_load_pressure(np.array([-x, x]), x0, k, dp),
                               [-dp, dp], rtol=1e-9)
    np.testing.assert_allclose(symmetric_internal_leakage(x, K, x0, k, dp),
                               2 * K * np.sqrt(dp) * x0**2 / (x0 + k * x), rtol=1e-7)


# --- Section 4.4: identification -----------------------------------------------------

def test_rated_flow_gain_moog_rating_hand_arithmetic():
    """Moog 760-723A: 40 L/min at 70 bar valve drop, 25 mA (Section 4.5).

    Q = 40/60000 = 6.666667e-4 m³/s, √(70e5 Pa) = 2645.7513 Pa^½,
    √2·Q / (2645.7513 · 0.025) = 9.4280904e-4 / 66.143783 = 1.4253933e-5.
    The thesis reports K = 1.46e-5 (2.4 % higher); that value is not asserted here.
    """
    K = rated_flow_gain(40e-3 / 60, 0.025, 70e5)
    np.testing.assert_allclose(K, 1.4253933e-5, rtol=1e-7)
    # The classical model Q ∝ √P_V: a rating at twice the drop and √2 the flow is the same K.
    np.testing.assert_allclose(rated_flow_gain(np.sqrt(2) * 40e-3 / 60, 0.025, 140e5), K,
                               rtol=1e-14)


def test_null_opening_and_load_pressure_hand_values():
    K, x0, k = THESIS
    q0 = np.sqrt(2) * K * np.sqrt(THESIS_DP) * x0
    np.testing.assert_allclose(null_opening_from_leakage(q0, K, THESIS_DP), x0, rtol=1e-14)
    # (4.15) with k = 0.293: 4·1.293² = 6.687396 → 5.687396/7.687396 = 0.7398339.
    np.testing.assert_allclose(load_pressure_at_null_opening(0.293, 1.0), 0.7398339, rtol=1e-7)
    # (4.15) is (4.12) at x = x0.
    np.testing.assert_allclose(load_pressure_at_null_opening(k, THESIS_DP),
                               symmetric_load_pressure(x0, x0, k, THESIS_DP), rtol=1e-14)


def test_k_range_maps_to_ratio_between_0_6_and_1():
    ks = np.logspace(-6, 6, 121)
    r = np.asarray(load_pressure_at_null_opening(ks, 1.0))
    lo, hi = LOAD_PRESSURE_RATIO_RANGE
    assert (lo, hi) == (0.6, 1.0)
    assert np.all(r > 0.6) and np.all(r < 1.0)
    assert np.all(np.diff(r) > 0)
    # k → 0: r = 0.6 + 0.64 k + O(k²) (dr/dk = 2/(F+1)²·8(1+k), F = 4(1+k)²).
    np.testing.assert_allclose(r[0] - 0.6, 0.64e-6, rtol=1e-4)
    assert load_pressure_at_null_opening(0.0, 1.0) == pytest.approx(0.6, rel=1e-15)
    # k → ∞: 1 − r = 2/(F+1) ≈ 1/(2(1+k)²).
    k_big = 1e3
    np.testing.assert_allclose(1.0 - load_pressure_at_null_opening(k_big, 1.0),
                               1.0 / (2 * (1 + k_big) ** 2), rtol=1e-6)
    # (4.16) inverts (4.15).
    ks = np.logspace(-3, 2, 26)
    back = leakage_gain_from_load_pressure(load_pressure_at_null_opening(ks, 3e7), 3e7)
    np.testing.assert_allclose(back, ks, rtol=1e-10)


@pytest.mark.parametrize("ratio", [0.6, 0.5, 1.0, 1.2, -0.7])
def test_leakage_gain_outside_range_raises(ratio):
    with pytest.raises(ValueError) as err:
        leakage_gain_from_load_pressure(ratio * 1e7, 1e7)
    msg = str(err.value)
    assert "load_pressure_at_x0" in msg and "0.6 < P_L(x0)/(P_S - P_R) < 1" in msg
    assert f"{ratio:g}" in msg


def test_leakage_gain_derivative_and_jit():
    dp, pl = 2e7, 0.8 * 2e7
    r = pl / dp
    dk_dpl = 0.5 * (1 - r) ** -1.5 * (1 + r) ** -0.5 / dp   # d/dP_L of (4.16)
    np.testing.assert_allclose(jax.grad(leakage_gain_from_load_pressure)(pl, dp), dk_dpl,
                               rtol=1e-12)
    # Under jit the range check cannot raise: out-of-range ratios give NaN.
    jitted = jax.jit(leakage_gain_from_load_pressure)
    assert np.isnan(jitted(0.5 * dp, dp))
    np.testing.assert_allclose(jitted(pl, dp), leakage_gain_from_load_pressure(pl, dp), rtol=1e-15)


def curve_with_nodes(x0, half_width, n):
    """A pressure-sensitivity input grid that contains ±x0 (so linear
    interpolation there is exact), shuffled."""
    xs = np.concatenate([np.linspace(-half_width, half_width, n), [x0, -x0]])
    return np.random.default_rng(n).permutation(xs)


def test_thesis_parameters_follow_from_consistent_manufacturer_data():
    """K = 1.46e-5, x0 = 8.28e-5 A, k = 0.293 at P_S = 137.9 bar, P_R = 0."""
    xs = curve_with_nodes(THESIS.null_opening, RATED_CURRENT, 201)
    data = synthetic_manufacturer_data(THESIS, THESIS_DP, RATED_CURRENT, xs)
    # The catalogue values such a valve shows (hand check of 4.13/4.11 at null):
    # Q_max = K √(ΔP/2) I_max = 1.46e-5 · 2625.83 · 0.025 = 9.5843e-4 m³/s (57.51 L/min).
    np.testing.assert_allclose(data["rated_flow"], 9.5843e-4, rtol=1e-4)
    np.testing.assert_allclose(data["null_leakage"] * 6e4, 0.38092, rtol=1e-4)   # L/min
    got = identify_from_manufacturer_data(data["rated_flow"], RATED_CURRENT, data["null_leakage"],
                                          xs, data["load_pressures"], THESIS_DP)
    assert isinstance(got, LeakageParameters)
    np.testing.assert_allclose(got, THESIS, rtol=1e-10)


valid = st.tuples(
    st.floats(-7.0, -3.0),   # log10 K
    st.floats(-6.0, -2.0),   # log10 x0
    st.floats(-3.0, 2.0),    # log10 k
    st.floats(6.0, 7.6),     # log10 ΔP
    st.floats(0.5, 3.0),     # log10 (I_max/x0)
)


@settings(max_examples=15, deadline=None)
@given(valid)
def test_round_trip_identification(logs):
    K, x0, k, dp, rated_ratio = (10.0**v for v in logs)
    params = LeakageParameters(K, x0, k)
    rated = rated_ratio * x0
    xs = curve_with_nodes(x0, rated, 81)
    xs = np.concatenate([xs, xs[:20]])                  # repeated readings
    data = synthetic_manufacturer_data(params, dp, rated, xs)
    got = identify_from_manufacturer_data(data["rated_flow"], rated, data["null_leakage"],
                                          xs, data["load_pressures"], dp)
    np.testing.assert_allclose(got, params, rtol=1e-10)


def test_identification_uses_odd_part_and_tolerates_one_sided_curves():
    xs = curve_with_nodes(THESIS.null_opening, RATED_CURRENT, 101)
    data = synthetic_manufacturer_data(THESIS, THESIS_DP, RATED_CURRENT, xs)
    args = (data["rated_flow"], RATED_CURRENT, data["null_leakage"])
    p = np.asarray(data["load_pressures"])
    # A null offset (constant added to P_L) cancels in (P_L(x0) − P_L(−x0))/2.
    got = identify_from_manufacturer_data(*args, xs, p + 0.05 * THESIS_DP, THESIS_DP)
    np.testing.assert_allclose(got.leakage_gain, THESIS.leakage_gain, rtol=1e-10)
    # Two sweep directions offset by ±c at the same inputs average out.
    both = identify_from_manufacturer_data(*args, np.concatenate([xs, xs]),
                                           np.concatenate([p + 3e5, p - 3e5]), THESIS_DP)
    np.testing.assert_allclose(both.leakage_gain, THESIS.leakage_gain, rtol=1e-10)
    # One side only: that side is used (−P_L(−x0) on the negative side).
    for keep in (xs >= 0, xs <= 0):
        one = identify_from_manufacturer_data(*args, xs[keep], p[keep], THESIS_DP)
        np.testing.assert_allclose(one.leakage_gain, THESIS.leakage_gain, rtol=1e-10)
    # Without the offset removal a one-sided offset curve gives a different k: the
    # odd-part test above can fail.
    off = identify_from_manufacturer_data(*args, xs[xs >= 0], p[xs >= 0] + 0.05 * THESIS_DP,
                                          THESIS_DP)
    assert abs(off.leakage_gain / THESIS.leakage_gain - 1) > 0.1


def test_interpolation_between_nodes_converges_at_second_order():
    """With ±x0 not on the grid, the read-off P_L(x0) has an O(h²) error."""
    errors = []
    for h in THESIS.null_opening * np.array([0.2, 0.1, 0.05]):
        # 9 points around each of ±x0 (same shape for every h), none on ±x0.
        near = THESIS.null_opening + (np.arange(-4, 5) + 0.37) * h
        xs = np.concatenate([near, -near])
        data = synthetic_manufacturer_data(THESIS, THESIS_DP, RATED_CURRENT, xs)
        got = identify_from_manufacturer_data(data["rated_flow"], RATED_CURRENT,
                                              data["null_leakage"], xs,
                                              data["load_pressures"], THESIS_DP)
        errors.append(abs(got.leakage_gain / THESIS.leakage_gain - 1))
    order = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 2e-3    # h = x0/20
    np.testing.assert_allclose(order, 2.0, atol=0.3)


def test_rating_at_another_valve_drop():
    xs = curve_with_nodes(THESIS.null_opening, RATED_CURRENT, 101)
    data = synthetic_manufacturer_data(THESIS, THESIS_DP, RATED_CURRENT, xs,
                                       rated_pressure_drop=70e5)
    got = identify_from_manufacturer_data(data["rated_flow"], RATED_CURRENT, data["null_leakage"],
                                          xs, data["load_pressures"], THESIS_DP,
                                          rated_pressure_drop=70e5)
    np.testing.assert_allclose(got, THESIS, rtol=1e-10)


def test_identification_is_traceable():
    xs = curve_with_nodes(THESIS.null_opening, RATED_CURRENT, 101)

    def round_trip(K, x0, k):
        d = synthetic_manufacturer_data(LeakageParameters(K, x0, k), THESIS_DP, RATED_CURRENT, xs)
        return identify_from_manufacturer_data(d["rated_flow"], RATED_CURRENT, d["null_leakage"],
                                               xs, d["load_pressures"], THESIS_DP)

    scale = jnp.array([0.9, 1.0, 1.1])
    # x0 stays at the grid node so interpolation is exact; K and k vary.
    got = jax.jit(jax.vmap(round_trip, in_axes=(0, None, 0)))(
        THESIS.flow_gain * scale, THESIS.null_opening, THESIS.leakage_gain * scale)
    np.testing.assert_allclose(got.flow_gain, THESIS.flow_gain * scale, rtol=1e-10)
    np.testing.assert_allclose(got.leakage_gain, THESIS.leakage_gain * scale, rtol=1e-10)
    np.testing.assert_allclose(got.null_opening, THESIS.null_opening, rtol=1e-10)


def test_identification_gradient_matches_finite_differences():
    """dk/dQ_S(0) through (4.14), the curve read-off and (4.16), vs central differences."""
    near = THESIS.null_opening + (np.arange(-4, 5) + 0.37) * 0.1 * THESIS.null_opening
    xs = np.concatenate([near, -near])                 # ±x0 inside a segment, not on a node
    d = synthetic_manufacturer_data(THESIS, THESIS_DP, RATED_CURRENT, xs)

    def k_of(q0):
        return identify_from_manufacturer_data(d["rated_flow"], RATED_CURRENT, q0, xs,
                                               d["load_pressures"], THESIS_DP).leakage_gain

    q0 = float(d["null_leakage"])
    step = 1e-5 * q0
    fd = (k_of(q0 + step) - k_of(q0 - step)) / (2 * step)
    np.testing.assert_allclose(jax.grad(k_of)(q0), fd, rtol=1e-7)
    assert abs(fd) > 0


# --- bad input ------------------------------------------------------------------------

@pytest.mark.parametrize("build, names", [
    (lambda: LeakyServovalve.symmetric(1e-5, -1e-4, 0.3), ["LeakyServovalve", "null_opening"]),
    (lambda: LeakyServovalve.symmetric(1e-5, 0.0, 0.3), ["null_opening", "> 0"]),
    (lambda: LeakyServovalve.symmetric(0.0, 1e-4, 0.3), ["supply_coefficients", "> 0"]),
    (lambda: LeakyServovalve.symmetric(1e-5, 1e-4, -0.1), ["supply_leakage_gains", ">= 0"]),
    (lambda: LeakyServovalve.symmetric(1e-5, 1e-4, float("nan")), ["leakage_gains", "finite"]),
    (lambda: LeakyServovalve.symmetric(1e-5, float("nan"), 0.3), ["null_opening", "finite"]),
    (lambda: LeakyServovalve(jnp.ones(3), jnp.ones(2), 1e-4, jnp.zeros(2), jnp.zeros(2)),
     ["supply_coefficients", "shape (..., 2)"]),
    (lambda: LeakyServovalve(jnp.ones(2), jnp.ones(2), jnp.array([1e-4, 2e-4]),
                             jnp.zeros(2), jnp.zeros(2)), ["null_opening", "batch shape"]),
    (lambda: rated_flow_gain(-1e-3, 0.025, 7e6), ["rated_flow_gain", "rated_flow", "> 0"]),
    (lambda: rated_flow_gain(1e-3, 0.0, 7e6), ["rated_input"]),
    (lambda: rated_flow_gain(1e-3, 0.025, float("nan")), ["pressure_drop", "finite"]),
    (lambda: null_opening_from_leakage(1e-5, 0.0, 7e6), ["flow_gain"]),
    (lambda: null_opening_from_leakage(-1e-5, 1e-5, 7e6), ["null_leakage"]),
    (lambda: load_pressure_at_null_opening(-0.1, 7e6), ["leakage_gain", ">= 0"]),
    (lambda: synthetic_manufacturer_data(LeakageParameters(1e-5, 0.0, 0.3), 7e6, 0.025, [0.0]),
     ["synthetic_manufacturer_data", "null_opening"]),
    (lambda: synthetic_manufacturer_data(LeakageParameters(-1e-5, 1e-4, 0.3), 7e6, 0.025, [0.0]),
     ["flow_gain"]),
    (lambda: synthetic_manufacturer_data(THESIS, 7e6, 0.025, [0.0, float("nan")]), ["inputs"]),
])
def test_bad_parameters_are_named(build, names):
    with pytest.raises(ParameterError) as err:
        build()
    for name in names:
        assert name in str(err.value)


def _identify(inputs, pressures, null_leakage=6.3e-6):
    return identify_from_manufacturer_data(9.58e-4, RATED_CURRENT, null_leakage, inputs,
                                           pressures, THESIS_DP)


@pytest.mark.parametrize("inputs, pressures, names", [
    (np.linspace(-1, 1, 3) * 1e-3, np.zeros(4), ["load_pressures", "same shape", "(3,)", "(4,)"]),
    (np.zeros((2, 3)), np.zeros((2, 3)), ["inputs", "one-dimensional"]),
    (np.array([1e-4]), np.array([1e6]), ["inputs", "at least 2"]),
    (np.array([-1e-4, 1e-4]), np.array([-1e7, np.nan]), ["load_pressures", "finite"]),
    (np.array([1e-3, 2e-3]), np.array([1e7, 1.1e7]), ["inputs=[0.001 .. 0.002]", "x0"]),
    (np.array([-1e-3, 1e-3]), np.array([1e7, -1e7]), ["P_L(x0)", "sign", "0.6 <"]),
])
def test_bad_curves_are_named(inputs, pressures, names):
    with pytest.raises(ParameterError) as err:
        _identify(inputs, pressures)
    for name in names:
        assert name in str(err.value)


# --- the servovalve in the full valve–cylinder model -------------------------------

def test_servovalve_in_full_system_settles_at_blocked_port_pressures():
    """A spring-held piston comes to rest: Q_1 = Q_2 = 0, so the chambers sit at the
    blocked-port pressures (4.6)/(4.8), P_L = (4.12), and the supply flow through the
    valve is the internal leakage (4.11) (x here is spool position in metres)."""
    K, x0, k, xv = 1e-5, 2e-4, 0.3, 1.5e-4
    valve = LeakyServovalve.symmetric(K, x0, k)
    cylinder = hj.DoubleActingCylinder.symmetric(5.8e-4, 40e-6, 0.05, 6.1e8, 0.0)
    load = hj.MassSpringDamper(20.0, damping=2e4, stiffness=1e8)
    supply = hj.Supply(1.6e7, 3.7e5)
    system = hj.ValveCylinderSystem(valve, cylinder, load, supply, hj.OpenLoop(hj.Constant(xv)))
    result = hj.simulate(system, jnp.linspace(0.0, 0.6, 4),
                         SolverSettings("tsit5", 1e-9, 1e-11, 20000))
    assert result.status == hj.Status.SUCCESS
    y = np.asarray(result.states[-1])
    dp = supply.pressure_difference
    np.testing.assert_allclose(y[2:4], valve.blocked_port_pressures(xv, supply), atol=1e-6 * dp)
    pl = symmetric_load_pressure(xv, x0, k, dp)
    np.testing.assert_allclose(result.outputs["P_L"][-1], pl, atol=1e-6 * dp)
    # Force balance at rest: k_s x_p = A P_L.
    np.testing.assert_allclose(y[0], 5.8e-4 * pl / 1e8, rtol=1e-5)
    q_s, q_r = valve.supply_and_return_flows(xv, jnp.asarray(y[2:4]), supply)
    qs_closed = symmetric_internal_leakage(xv, K, x0, k, dp)
    np.testing.assert_allclose([q_s, q_r], [qs_closed, qs_closed], rtol=1e-5)
