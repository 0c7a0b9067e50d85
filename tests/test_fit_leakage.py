"""Chapter 4 leakage model fitted to synthetic data with a known truth."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax.components.valves.identification import LeakageParameters
from hydrajax.components.valves.servo import symmetric_internal_leakage, symmetric_load_pressure
from hydrajax.workflows.fitting import (
    AbstractCurveTerm,
    FitParameter,
    FitSettings,
    ValveTestModel,
    fit,
    fit_many,
    stack_channels,
)
from hydrajax.workflows.fitting import leakage as lk
from hydrajax import LeakyServovalve, Supply

TRUTH = lk.THESIS_PARAMETERS  # K = 1.46e-5, x0 = 8.28e-5 A, k = 0.293
TRUE = np.array(TRUTH)
BAR = 1e5
PRESSURES = np.array([70.0, 105.0, 137.9, 207.0]) * BAR
X = jnp.linspace(-2e-3, 2e-3, 101)  # input current [A], ±24 x0
SETTINGS = FitSettings(rtol=1e-10, atol=1e-12, max_steps=300)
OFF_BY_3 = LeakageParameters(3 * TRUTH[0], TRUTH[1] / 3, 3 * TRUTH[2])


def data(seed, pressures=PRESSURES, noise=0.005, x=X):
    return lk.synthetic_blocked_port_data(lk.symmetric_model(TRUTH), x, pressures, noise,
                                          jax.random.key(seed))


@pytest.fixture(scope="module")
def multi_pressure_fit():
    d = data(0)
    return d, fit(lk.symmetric_model(OFF_BY_3), lk.symmetric_parameters(),
                  lk.blocked_port_channels(d), SETTINGS)


def test_recovers_truth_from_all_pressures(multi_pressure_fit):
    _, r = multi_pressure_fit
    assert bool(r.converged), r.message
    np.testing.assert_array_less(np.abs(np.asarray(r.estimates) / TRUE - 1), 0.01)
    assert r.unidentifiable == ()
    assert 0.8 < float(r.reduced_chi2) < 1.2  # sigmas are the true noise levels


def test_recovers_truth_from_one_pressure():
    # as many points as the four-pressure data set: the compiled fit is reused
    d = data(1, pressures=[137.9 * BAR], x=jnp.linspace(-2e-3, 2e-3, 4 * X.size))
    r = fit(lk.symmetric_model(OFF_BY_3), lk.symmetric_parameters(),
            lk.blocked_port_channels(d), SETTINGS)
    assert bool(r.converged), r.message
    np.testing.assert_array_less(np.abs(np.asarray(r.estimates) / TRUE - 1), 0.02)


@pytest.mark.slow
def test_covariance_matches_spread_over_noise_seeds_and_multistart():
    """One compiled call: 60 noise seeds, each from its own start (×3 off in
    alternating directions); the spread of the estimates against the mean
    standard error from the Jacobian, within 20 %."""
    n = 60
    sets = [lk.blocked_port_channels(data(100 + i)) for i in range(n)]
    signs = np.where(np.arange(n)[:, None] % 2 == 0, 1.0, -1.0) * np.array([1.0, -1.0, 1.0])
    starts = TRUE * 3.0 ** signs
    r = fit_many(lk.symmetric_model(TRUTH), lk.symmetric_parameters(), stack_channels(sets),
                 SETTINGS, starts=starts, batched_channels=True)
    assert np.all(np.asarray(r.converged))
    logs = np.log(np.asarray(r.estimates) / TRUE)
    spread = logs.std(axis=0, ddof=1)
    predicted = np.mean(np.asarray(r.standard_errors) / np.asarray(r.estimates), axis=0)
    np.testing.assert_allclose(spread, predicted, rtol=0.2)
    # no bias beyond the scatter of the mean
    np.testing.assert_array_less(np.abs(logs.mean(axis=0)), 4 * spread / np.sqrt(n))


def test_closed_form_round_trip_on_noiseless_curves():
    """Section 4.4 on exact model curves: K from a rated flow generated without
    leakage (the assumption of 4.13), x0 and k recovered; k only to the accuracy
    of interpolating P_L at x0 on a fine grid."""
    x = jnp.linspace(-4e-4, 4e-4, 4001)
    dp = 137.9 * BAR
    q_rated = TRUTH[0] * np.sqrt(70 * BAR / 2) * 0.025  # classical rated flow
    cf = lk.closed_form_estimate(q_rated, 0.025, 70 * BAR, x,
                                 symmetric_internal_leakage(x, *TRUTH, dp),
                                 symmetric_load_pressure(x, TRUTH[1], TRUTH[2], dp), dp)
    np.testing.assert_allclose(np.array(cf), TRUE, rtol=1e-9)


def test_closed_form_versus_least_squares(multi_pressure_fit):
    """Rated flow taken from the leaky model (Q_1S − Q_1R at 25 mA, 70 bar): eq. 4.13
    then overestimates K by exactly [(x0 + I) − x0²/(x0 + k I)]/I − 1 (Section 4.5),
    x0 from 4.14 compensates so that Q_S(0) stays on the data, and the
    least-squares curves are closer to the truth than the closed-form ones."""
    d, r = multi_pressure_fit
    rated_input, rated_drop = 0.025, 70 * BAR
    model = lk.symmetric_model(TRUTH)
    q_rated = float(model.control_flow(jnp.asarray([rated_input]), rated_drop)[0])
    n = X.size
    sel = slice(2 * n, 3 * n)  # the 137.9 bar curves
    cf = lk.closed_form_estimate(q_rated, rated_input, rated_drop, d["x"][sel], d["Q_S"][sel],
                                 d["P_L"][sel], 137.9 * BAR)
    K, x0, k = TRUTH
    bias = ((x0 + rated_input) - x0**2 / (x0 + k * rated_input)) / rated_input
    assert float(cf.flow_gain) / K == pytest.approx(bias, rel=1e-12)
    assert bias > 1.0
    ls = LeakageParameters(*np.asarray(r.estimates))
    for i, ps in enumerate(PRESSURES):
        part = slice(i * n, (i + 1) * n)
        e_cf = lk.curve_errors(cf, X, ps, d["Q_S_true"][part], d["P_L_true"][part])
        e_ls = lk.curve_errors(ls, X, ps, d["Q_S_true"][part], d["P_L_true"][part])
        assert e_ls["Q_S"] < e_cf["Q_S"] and e_ls["P_L"] < e_cf["P_L"]


PORT_SWAP = [3, 2, 1, 0, 7, 6, 5, 4, 8]  # K_1S<->K_2R, K_2S<->K_1R, k_1S<->k_2R, k_2S<->k_1R


def _port_valve(p):
    return LeakyServovalve(jnp.array([p[0], p[1]]), jnp.array([p[2], p[3]]), p[8],
                           jnp.array([p[4], p[5]]), jnp.array([p[6], p[7]]))


@pytest.mark.slow
def test_per_port_identifiability():
    """Blocked-port curves cannot tell the ports apart: they are exactly invariant
    under K_1S<->K_2R, K_1R<->K_2S, k_1S<->k_2R, k_1R<->k_2S (eqs. 4.6-4.10: for
    x > 0 port 1 enters through (K_1S/K_1R, k_1R) and port 2 through (K_2R/K_2S,
    k_2S), symmetrically in Q_S and P_L; likewise for x < 0). A per-port fit is
    therefore locally identifiable (full rank) but not globally: from noiseless data
    of an asymmetric valve it lands on a curve-equivalent point. From the pressure
    curve alone only K ratios enter, and the four K are reported by name."""
    truth = np.array([1.3e-5, 1.6e-5, 1.5e-5, 1.4e-5, 0.25, 0.35, 0.3, 0.2, 8e-5])
    a, b = ValveTestModel(_port_valve(truth)), ValveTestModel(_port_valve(truth[PORT_SWAP]))
    sup = Supply(137.9 * BAR)
    np.testing.assert_allclose(a.internal_leakage(X, sup), b.internal_leakage(X, sup),
                               rtol=1e-13)
    np.testing.assert_allclose(a.load_pressure(X, sup), b.load_pressure(X, sup),
                               rtol=1e-12, atol=1e-6)

    d = lk.synthetic_blocked_port_data(a, X, PRESSURES[1:3], 0.0, jax.random.key(0))
    d["sigma_Q"] = jnp.full_like(d["Q_S"], 3e-8)
    d["sigma_P"] = jnp.full_like(d["P_L"], 5e4)
    q_ch, p_ch = lk.blocked_port_channels(d)
    start = ValveTestModel(LeakyServovalve.symmetric(1.45e-5, 8e-5, 0.28))
    params = lk.port_parameters()
    r = fit(start, params, (q_ch, p_ch), FitSettings(1e-12, 1e-14, 500))
    assert bool(r.converged), r.message
    assert int(r.rank) == 9 and r.unidentifiable == ()
    # the curves are reproduced to 1e-4 of full scale ...
    assert float(r.channel_rms["P_L"]) < 1e-4 * 105 * BAR
    assert float(r.channel_rms["Q_S"]) < 1e-4 * float(jnp.max(d["Q_S"]))
    # ... by parameters that are neither the truth nor its port-swapped image
    est = np.asarray(r.estimates)
    assert np.max(np.abs(est / truth - 1)) > 0.03
    assert np.max(np.abs(est / truth[PORT_SWAP] - 1)) > 0.03

    r_p = fit(start, params, (p_ch,), SETTINGS)
    assert {"K_1S", "K_2S", "K_1R", "K_2R"} <= set(r_p.unidentifiable)
    assert np.all(np.isinf(np.asarray(r_p.standard_errors)[:4]))


def test_sensitivities_against_closed_forms_and_finite_differences():
    x = jnp.linspace(-1e-3, 1e-3, 41)
    dp = 137.9 * BAR
    s = lk.sensitivities(TRUTH, x, dp)
    # Q_S is proportional to K: dQ_S/dlnK = Q_S
    np.testing.assert_allclose(s["dQ_S/dlnK"], symmetric_internal_leakage(x, *TRUTH, dp),
                               rtol=1e-12)
    h = 1e-6
    for name, idx in (("dQ_S/dlnx0", 1), ("dQ_S/dlnk", 2), ("dP_L/dlnx0", 1), ("dP_L/dlnk", 2)):
        up, dn = np.array(TRUTH, float), np.array(TRUTH, float)
        up[idx] *= np.exp(h)
        dn[idx] *= np.exp(-h)
        if name.startswith("dQ"):
            fd = (symmetric_internal_leakage(x, *up, dp) - symmetric_internal_leakage(x, *dn, dp))
        else:
            fd = (symmetric_load_pressure(x, up[1], up[2], dp)
                  - symmetric_load_pressure(x, dn[1], dn[2], dp))
        scale = np.max(np.abs(s[name]))
        np.testing.assert_allclose(s[name], fd / (2 * h), atol=1e-6 * scale)
    # at null P_L = 0 whatever x0 and k; k matters only away from null
    mid = int(np.argmin(np.abs(np.asarray(x))))
    assert abs(float(s["dP_L/dlnk"][mid])) < 1e-6 * np.max(np.abs(s["dP_L/dlnk"]))
    assert abs(float(s["dQ_S/dlnk"][mid])) < 1e-3 * np.max(np.abs(s["dQ_S/dlnk"]))


class ConstantLeakage(AbstractCurveTerm):
    """Test-only extra term: a constant flow added to Q_S [m³/s]."""

    flow: jax.Array

    def internal_leakage(self, x, supply):
        return jnp.full_like(jnp.asarray(x, float), 1.0) * self.flow


def test_extra_curve_term_is_fitted_by_path():
    """The model stays open: an added term's parameter is fitted beside (K, x0, k)."""
    truth = ValveTestModel(lk.symmetric_model(TRUTH).valve, (ConstantLeakage(jnp.asarray(2e-6)),))
    d = lk.synthetic_blocked_port_data(truth, X, PRESSURES[1:3], 0.005, jax.random.key(0))
    d["Q_S"], d["P_L"] = d["Q_S_true"], d["P_L_true"]  # noiseless, weighted as 0.5 % noise
    start = ValveTestModel(lk.symmetric_model(OFF_BY_3).valve,
                           (ConstantLeakage(jnp.asarray(5e-7)),))
    params = lk.symmetric_parameters() + [FitParameter("Q_0", "terms[0].flow", 1e-9, 1e-3, "log",
                                                       "m^3/s")]
    r = fit(start, params, lk.blocked_port_channels(d), SETTINGS)
    assert bool(r.converged), r.message
    np.testing.assert_allclose(r.estimates, [*TRUE, 2e-6], rtol=1e-6)
