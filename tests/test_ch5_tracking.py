"""Chapter 5 closed loop: reduced dynamics (5.14), Routh–Hurwitz boundary, sweeps."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hydrajax as hj
import hydrajax.workflows.bulk_modulus_robustness as robustness
from hydrajax.workflows.bulk_modulus_robustness import tracking
from hydrajax.systems import linear

BN = robustness.NOMINAL_BULK_MODULUS
KP, KV = robustness.gains()
LOAD = (robustness.MASS, robustness.DAMPING, robustness.STIFFNESS)
A, W = robustness.SINE_AMPLITUDE, 2 * np.pi * robustness.SINE_FREQUENCY
BETA_STAR = float(linear.routh_hurwitz_boundary(*LOAD, KP, KV, robustness.FORCE_GAIN)[1])


@pytest.fixture(scope="module")
def run():
    """The sine loop (20 periods, 100 samples each), compiled once for all β."""
    return robustness.runner("sine")


def _reduced_error(beta, ts):
    """e(t) of (5.14) with exact cancellation, from scipy at tight tolerance:
    m(ë + k_v ė + k_p e) = y,  εẏ = −Ky − εḣ,  ḣ = (b − m k_v)ë + (k − m k_p)ė + Ḟ_d."""
    m, b, k = LOAD
    eps, kk = 1 / beta, robustness.FORCE_GAIN

    def rhs(t, z):
        e, de, y = z
        dde = y / m - KV * de - KP * e
        # F_d = m ẍ_d + b ẋ_d + k x_d for x_d = A sin(ωt)
        dfd = A * (-m * W**3 * np.cos(W * t) - b * W**2 * np.sin(W * t) + k * W * np.cos(W * t))
        dh = (b - m * KV) * dde + (k - m * KP) * de + dfd
        return [de, dde, (-kk * y - eps * dh) / eps]

    sol = solve_ivp(rhs, (ts[0], ts[-1]), [0.0, 0.0, 0.0], method="DOP853", t_eval=ts,
                    rtol=1e-12, atol=1e-16)
    return sol.y[0]


@pytest.mark.parametrize("ratio", [1.0, 10.0])
def test_exact_cancellation_gives_reduced_dynamics(run, ratio):
    out = run(jnp.asarray(ratio * BN))
    n = 6 * 100 + 1  # the first six periods: transient and periodic regime
    ts, e = np.asarray(out["ts"])[:n], np.asarray(out["error"])[:n]
    e_ref = _reduced_error(ratio * BN, ts)
    assert int(out["status"]) == hj.Status.SUCCESS
    assert float(out["saturation_fraction"]) == 0.0
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-4 * np.max(np.abs(e_ref)))


def test_steady_error_is_the_frequency_response_and_falls_as_one_over_beta(run):
    ss = {}
    for ratio in (1.0, 3.0, 10.0):
        out = run(jnp.asarray(ratio * BN))
        gain = abs(linear.error_frequency_response(W, ratio * BN, *LOAD, KP, KV,
                                                     robustness.FORCE_GAIN))
        ss[ratio] = float(out["ss_error"])
        # sampled max of a sinusoid, 100 samples per period: within 1 − cos(π/100)
        assert ss[ratio] == pytest.approx(A * gain, rel=1e-3)
    # singular perturbation: e = O(ε) = O(1/β)
    assert ss[1.0] / ss[10.0] == pytest.approx(10.0, rel=0.01)


def test_routh_hurwitz_boundary_is_the_thesis_value():
    assert BETA_STAR / BN == pytest.approx(0.0911, abs=5e-5)  # thesis: 0.091 β_nom
    for ratio, stable in ((0.99, False), (1.01, True)):
        poles = np.roots(linear.closed_loop_polynomial(ratio * BETA_STAR, *LOAD, KP, KV,
                                                          robustness.FORCE_GAIN))
        assert (np.max(poles.real) < 0) == stable


def test_simulated_boundary_matches_routh_hurwitz(run):
    for ratio, expected in ((0.99, tracking.Verdict.UNSTABLE), (1.01, tracking.Verdict.STABLE)):
        assert int(run(jnp.asarray(ratio * BETA_STAR))["verdict"]) == expected
    # the measured envelope growth rate is the real part of the dominant pole
    for ratio in (0.095, 0.10):
        sigma = float(run(jnp.asarray(ratio * BN))["growth_rate"])
        poles = np.roots(linear.closed_loop_polynomial(ratio * BN, *LOAD, KP, KV,
                                                          robustness.FORCE_GAIN))
        assert sigma == pytest.approx(np.max(poles.real), rel=0.02)


def test_bisection_locates_the_boundary_to_a_tenth_of_a_percent(run):
    beta, (lo, hi), history = tracking.bisect_marginal(run, 0.09 * BN, 0.0925 * BN, rtol=1e-3)
    assert hi / lo - 1 < 1e-3 and lo < beta < hi
    # the simulated boundary is the Routh–Hurwitz one of the cancelled loop to 0.1 %;
    # what is left is the bias of the period-difference growth fit over a 10-period
    # window (the marginal mode, 19.7 Hz, is close to the 2nd harmonic of the forcing)
    assert abs(beta / BETA_STAR - 1) < 1e-3
    assert len(history) >= 6


def test_valve_saturated_oscillation_is_unstable(run):
    out = run(jnp.asarray(0.06 * BN))
    assert int(out["status"]) == hj.Status.SUCCESS  # bounded by the valve, not diverged
    assert float(out["saturation_fraction"]) > 0
    assert int(out["verdict"]) == tracking.Verdict.UNSTABLE
    # the window's saturation share is the share of its samples with |x_v| >= L
    xv = np.asarray(out["x_v"])[1000:2000]
    assert float(out["saturation_fraction"]) == np.mean(np.abs(xv) >= robustness.SPOOL_STROKE)


def test_saturation_alone_makes_the_verdict_unstable():
    ok = hj.Status.SUCCESS
    assert int(tracking.verdict(ok, -0.5, 0.0)) == tracking.Verdict.STABLE
    assert int(tracking.verdict(ok, -0.5, 0.01)) == tracking.Verdict.UNSTABLE
    assert int(tracking.verdict(ok, 0.1, 0.0)) == tracking.Verdict.UNSTABLE
    assert int(tracking.verdict(hj.Status.OUT_OF_STROKE, jnp.nan, 0.0)) == tracking.Verdict.UNSTABLE
    assert int(tracking.verdict(hj.Status.MAX_STEPS, jnp.nan, 0.0)) == \
        tracking.Verdict.UNDETERMINED


def test_robust_means_stable_and_at_most_the_bound():
    v = [tracking.Verdict.UNSTABLE, tracking.Verdict.STABLE, tracking.Verdict.STABLE,
         tracking.Verdict.STABLE, tracking.Verdict.UNDETERMINED, tracking.Verdict.STABLE]
    err = [1e-4, 1e-3, 5e-4, 2e-4, 1e-4, np.nan]
    assert list(tracking.robust_mask(v, err, 1e-3)) == [False, True, True, True, False, False]
    assert tracking.robust_range([1, 2, 3, 4, 5, 6], v, err, 1e-3) == (2.0, 4.0)
    assert tracking.robust_range([1, 2], v[:1] * 2, err[:2], 1e-3) is None


def test_sweep_is_vmapped_and_ranges_are_contiguous(run):
    ratios = np.array([0.06, 0.2, 1.0, 5.0])
    out = tracking.beta_sweep(run, ratios * BN)
    for i, r in enumerate(ratios):
        single = run(jnp.asarray(r * BN))
        assert out["max_error"][i] == pytest.approx(float(single["max_error"]), rel=1e-6)
    assert list(out["verdict"]) == [0, 1, 1, 1]
    assert tracking.robust_range(ratios, out["verdict"], out["max_error"], 1e-3) == (0.2, 5.0)


def test_marginal_beta_gradient_in_force_gain():
    """β* = c_2/K: ∂β*/∂K = −β*/K (c_2 does not depend on K)."""
    f = lambda kk: linear.routh_hurwitz_boundary(*LOAD, KP, KV, kk)[1]  # noqa: E731
    g = float(jax.grad(f)(robustness.FORCE_GAIN))
    h = 1e-5 * robustness.FORCE_GAIN
    fd = (float(f(robustness.FORCE_GAIN + h)) - float(f(robustness.FORCE_GAIN - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-6)
    assert g == pytest.approx(-BETA_STAR / robustness.FORCE_GAIN, rel=1e-9)


def test_max_error_sensitivities_autodiff_vs_finite_differences():
    settings = hj.SolverSettings("tsit5", rtol=1e-10, atol=1e-12, max_steps=100_000)
    p0 = jnp.array([KP, KV, robustness.FORCE_GAIN])
    f = eqx.filter_jit(lambda p: robustness.max_error_of_gains(p, settings=settings))
    grad = np.asarray(eqx.filter_jit(jax.jacfwd(lambda p: robustness.max_error_of_gains(
        p, settings=settings)))(p0))
    fd = []
    for i in range(3):
        h = 1e-4 * float(p0[i])
        fd.append((float(f(p0.at[i].add(h))) - float(f(p0.at[i].add(-h)))) / (2 * h))
    np.testing.assert_allclose(grad, fd, rtol=1e-4)
    # larger gains track better
    assert np.all(grad < 0)


def test_slowly_drifting_beta_keeps_the_error_bounded(run):
    """β falls smoothly from β_nom to 0.2 β_nom over the run (entrained air, heating):
    the error stays bounded and follows the static (frozen-β) error of the β reached."""
    out = robustness.drifting_beta_run("sine", 0.2)
    assert int(out["status"]) == hj.Status.SUCCESS
    per = out["period_max_error"]
    static_end = float(run(jnp.asarray(0.2 * BN))["ss_error"])
    static_nom = float(run(jnp.asarray(BN))["ss_error"])
    assert per[0] == pytest.approx(static_nom, rel=0.05)
    # bounded: never above the static error at the lowest β, and ending near it
    assert np.max(per) <= 1.05 * static_end
    assert per[-1] == pytest.approx(static_end, rel=0.1)
    assert float(out["saturation_fraction"]) == 0.0  # spool inside ±L as β falls
    assert float(out["beta"][-1]) == pytest.approx(0.2 * BN, rel=1e-12)


def test_servovalve_leakage_degrades_tracking_near_null():
    """The thesis's future work: a leaking servovalve (Ch. 4 model) in the plant while the
    law assumes the leak-free valve; 1 mm sine at β_nom."""
    out = robustness.leakage_study(n_periods=8)
    free, leak = out["leak_free"], out["leaking"]
    assert int(free["status"]) == int(leak["status"]) == hj.Status.SUCCESS
    # leak-free: the cancelled loop's frequency response (linear, so ∝ amplitude)
    gain = abs(linear.error_frequency_response(W, BN, *LOAD, KP, KV, robustness.FORCE_GAIN))
    assert float(free["ss_error"]) == pytest.approx(1e-3 * gain, rel=2e-3)
    # with leakage the error near null is two orders of magnitude larger, still bounded
    assert float(leak["max_error"]) > 100 * float(free["max_error"])
    assert float(leak["max_error"]) < 1e-3
