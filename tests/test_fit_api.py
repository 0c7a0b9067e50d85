"""The fitting API on problems with independent answers: scipy least squares,
finite differences, exact degeneracies, a time series through the kernel."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize

import hydrajax as hj
from hydrajax.workflows.fitting import (
    Channel,
    FitParameter,
    FitSettings,
    fit,
    fit_many,
    replace_channel_data,
    stack_channels,
    time_series_channel,
)


class Decay(eqx.Module):
    """y(t) = a exp(−b t) + c; ``d`` enters nowhere."""

    a: jax.Array
    b: jax.Array
    c: jax.Array
    d: jax.Array


def predict_decay(m, t):
    return m.a * jnp.exp(-m.b * t) + m.c


def predict_product(m, t):
    return m.a * m.b * t + m.c


T = jnp.linspace(0.0, 4.0, 60)
TRUE = Decay(jnp.asarray(2.0), jnp.asarray(1.3), jnp.asarray(0.4), jnp.asarray(5.0))
SIGMA = 0.02
NOISE = np.random.default_rng(3).standard_normal(T.shape)
OBS = predict_decay(TRUE, T) + SIGMA * NOISE
SETTINGS = FitSettings(rtol=1e-12, atol=1e-14, max_steps=200)
START = Decay(jnp.asarray(1.0), jnp.asarray(0.5), jnp.asarray(0.0), jnp.asarray(5.0))
PARAMS = [FitParameter("a", "a", 1e-3, 1e3, "log"), FitParameter("b", "b", 1e-3, 1e3, "log"),
          FitParameter("c", "c", -10.0, 10.0, "linear")]


@pytest.fixture(scope="module")
def decay_fit():
    return fit(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)


def test_matches_scipy_least_squares_and_covariance(decay_fit):
    def res(p):
        return (p[0] * np.exp(-p[1] * np.asarray(T)) + p[2] - np.asarray(OBS)) / SIGMA

    ref = scipy.optimize.least_squares(res, [1.0, 0.5, 0.0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    r = decay_fit
    assert bool(r.converged), r.message
    np.testing.assert_allclose(r.estimates, ref.x, rtol=1e-8)
    dof = T.size - 3
    cov = np.linalg.inv(ref.jac.T @ ref.jac) * (2 * ref.cost / dof)
    np.testing.assert_allclose(r.covariance, cov, rtol=1e-6)
    np.testing.assert_allclose(r.standard_errors, np.sqrt(np.diag(cov)), rtol=1e-6)
    assert r.unidentifiable == ()
    assert float(r.channel_rms["y"]) == pytest.approx(np.sqrt(np.mean((ref.fun * SIGMA) ** 2)))
    # the fitted model carries the estimates
    assert float(r.model.b) == pytest.approx(float(r.estimates[1]))


def test_sigma_covariance_is_absolute():
    r = fit(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)],
            FitSettings(1e-12, 1e-14, 200, covariance="sigma"))
    scaled = fit(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)
    np.testing.assert_allclose(np.asarray(r.covariance) * float(r.reduced_chi2),
                               scaled.covariance, rtol=1e-9)


def test_unused_parameter_reported_by_name_not_nan():
    params = PARAMS + [FitParameter("d", "d", 1e-3, 1e3, "log")]
    r = fit(START, params, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)
    assert r.unidentifiable == ("d",)
    se = np.asarray(r.standard_errors)
    assert np.isinf(se[3]) and np.all(np.isfinite(se[:3])) and not np.any(np.isnan(se))
    assert "not identifiable from these data: d" in r.summary()
    assert int(r.rank) == 3


def test_product_degeneracy_names_both_parameters():
    obs = predict_product(TRUE, T)
    r = fit(START, PARAMS, [Channel("y", predict_product, T, obs, SIGMA)], SETTINGS)
    assert set(r.unidentifiable) == {"a", "b"}
    assert np.isfinite(float(r.standard_errors[2]))
    # the identified combination a·b is still fitted
    assert float(r.estimates[0] * r.estimates[1]) == pytest.approx(2.0 * 1.3, rel=1e-8)


def test_non_convergence_is_reported():
    r = fit(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)],
            FitSettings(1e-12, 1e-14, max_steps=2))
    assert not bool(r.converged)
    assert "maximum number of steps" in r.message


@pytest.mark.parametrize("scale,lower", [("log", 1e-3), ("linear", 0.0)])
def test_a_parameter_pushed_against_its_bound_is_reported_at_it(scale, lower):
    # the data want a = 2; its upper bound is 1.5: the estimate creeps towards 1.5
    params = [FitParameter("a", "a", lower, 1.5, scale)] + PARAMS[1:]
    r = fit(START, params, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)
    assert float(r.estimates[0]) == pytest.approx(1.5, rel=1e-4)
    assert np.asarray(r.at_bound).tolist() == [True, False, False]


def test_bounds_and_paths_are_checked():
    with pytest.raises(hj.ParameterError, match=r"name='b'.*initial value 5000.*\(0.001, 1000\)"):
        fit(Decay(jnp.asarray(1.0), jnp.asarray(5e3), jnp.asarray(0.0), jnp.asarray(1.0)),
            PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)
    with pytest.raises(hj.ParameterError, match=r"has no field 'e'"):
        fit(START, [FitParameter("e", "e")], [Channel("y", predict_decay, T, OBS, SIGMA)],
            SETTINGS)
    with pytest.raises(hj.ParameterError, match="lower=-1 .* must be > 0 with scale='log'"):
        FitParameter("a", "a", -1.0, 1.0, "log")
    with pytest.raises(hj.ParameterError, match="lower=2 must be < upper=1"):
        FitParameter("a", "a", 2.0, 1.0)
    with pytest.raises(hj.ParameterError, match="index \\[2\\] is out of range"):
        fit(hj.LeakyServovalve.symmetric(1e-5, 1e-4, 0.3),
            [FitParameter("K", "supply_coefficients[2]")],
            [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS)
    with pytest.raises(hj.ParameterError, match="sigma"):
        Channel("y", predict_decay, T, OBS, -1.0)


@pytest.mark.parametrize("lower,upper", [(0.5, 4.0), (0.5, None), (None, 4.0), (None, None)])
@pytest.mark.parametrize("scale", ["log", "linear"])
def test_internal_transform_round_trip(lower, upper, scale):
    p = FitParameter("a", "a", lower, upper, scale, typical=2.0)
    theta = jnp.asarray([0.6, 1.0, 3.9])
    np.testing.assert_allclose(p.theta_from_u(p.u_from_theta(theta)), theta, rtol=1e-12)


@pytest.mark.parametrize("strategy", ["vmap", "sequential", "auto"])
def test_multistart_in_one_call(decay_fit, strategy):
    """Each start's fit equals the single fit from that start, whichever way the batch runs."""
    starts = np.array([[1.0, 0.5, 0.0], [6.0, 4.0, -1.0], [0.5, 0.2, 1.0]])
    r = fit_many(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS,
                 starts=starts, strategy=strategy)
    assert np.all(np.asarray(r.converged))
    np.testing.assert_allclose(r.estimates, np.broadcast_to(decay_fit.estimates, (3, 3)),
                               rtol=1e-7)
    np.testing.assert_allclose(r.initial, starts)
    for i, start in enumerate(starts):
        single = fit(START, PARAMS, [Channel("y", predict_decay, T, OBS, SIGMA)], SETTINGS,
                     initial=start)
        np.testing.assert_allclose(r.standard_errors[i], single.standard_errors, rtol=1e-7)
        if strategy == "sequential":  # the same solve as fit(), step for step
            assert int(r.num_steps[i]) == int(single.num_steps)
    assert r[1].names == ("a", "b", "c") and r.channel_units == ("",)


def test_batched_datasets_fit_sequentially_equal_vmapped():
    """Two datasets (the second with other noise) in one call: both strategies agree."""
    other = predict_decay(TRUE, T) + SIGMA * np.random.default_rng(9).standard_normal(T.shape)
    chans = stack_channels([[Channel("y", predict_decay, T, OBS, SIGMA)],
                            [Channel("y", predict_decay, T, other, SIGMA)]])
    results = [fit_many(START, PARAMS, chans, SETTINGS, batched_channels=True, strategy=s)
               for s in ("vmap", "sequential")]
    np.testing.assert_allclose(results[0].estimates, results[1].estimates, rtol=1e-10)
    np.testing.assert_allclose(results[0].cost, results[1].cost, rtol=1e-10)
    assert not np.allclose(results[1].estimates[0], results[1].estimates[1])


def test_free_mask_holds_the_others_and_fits_like_the_subset():
    """A fit with a free mask over (a, b, c) equals the fit of the free subset alone
    (c held at a value on its bound, which a fitted start may not be); the mask is an
    input: every subset runs one compiled program."""
    held_c = Decay(jnp.asarray(1.0), jnp.asarray(0.5), jnp.asarray(-10.0), jnp.asarray(5.0))
    chans = [Channel("y", predict_decay, T, OBS, SIGMA)]
    subset = fit(held_c, PARAMS[:2], chans, SETTINGS)

    def res(p):  # the same problem by scipy, c fixed at -10
        return (p[0] * np.exp(-p[1] * np.asarray(T)) - 10.0 - np.asarray(OBS)) / SIGMA

    ref = scipy.optimize.least_squares(res, [1.0, 0.5], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    masked = fit(held_c, PARAMS, chans, SETTINGS, free=np.array([True, True, False]))
    assert bool(masked.converged), masked.message
    assert float(masked.estimates[2]) == -10.0 and float(masked.model.c) == -10.0
    np.testing.assert_allclose(masked.estimates[:2], ref.x, rtol=1e-8)
    part = masked.restricted([0, 1])
    assert part.names == ("a", "b")
    for field in ("estimates", "standard_errors", "covariance", "singular_values"):
        np.testing.assert_allclose(getattr(part, field), getattr(subset, field), rtol=1e-7)
    assert int(masked.rank) == 2 and masked.unidentifiable == ("c",)
    assert float(masked.reduced_chi2) == pytest.approx(float(subset.reduced_chi2), rel=1e-9)
    # another subset, another held value: no new program
    before = hj.workflows.fitting.solve._fit_jit._cached._cache_size()
    fit(START, PARAMS, chans, SETTINGS, free=np.array([True, False, True]))
    assert hj.workflows.fitting.solve._fit_jit._cached._cache_size() == before


@pytest.mark.parametrize("strategy", ["vmap", "sequential"])
def test_free_masks_per_fit_in_one_call(strategy):
    """fit_many with one free mask per start: each row equals the single masked fit."""
    chans = [Channel("y", predict_decay, T, OBS, SIGMA)]
    starts = np.array([[1.0, 0.5, 0.0], [1.0, 0.5, 0.3], [6.0, 4.0, -1.0]])
    free = np.array([[True, True, True], [True, True, False], [False, True, True]])
    r = fit_many(START, PARAMS, chans, SETTINGS, starts=starts, free=free, strategy=strategy)
    for i in range(3):
        single = fit(START, PARAMS, chans, SETTINGS, initial=starts[i], free=free[i])
        np.testing.assert_allclose(r.estimates[i], single.estimates, rtol=1e-7)
        np.testing.assert_array_equal(np.asarray(r.estimates[i])[~free[i]], starts[i][~free[i]])
    with pytest.raises(hj.ParameterError, match=r"free has shape \(2,\)"):
        fit(START, PARAMS, chans, SETTINGS, free=np.array([True, False]))


@pytest.mark.slow
def test_implicit_gradients_match_finite_differences():
    """d(fitted θ)/d(sensor bias) and d(fitted θ)/d(fixed parameter d·…): implicit
    differentiation through the optimum vs refits at ±h."""
    channels = [Channel("y", predict_decay, T, OBS, SIGMA)]

    def estimates(bias, c_fixed):
        model = eqx.tree_at(lambda m: m.c, START, c_fixed)
        chs = replace_channel_data(channels, [OBS + bias])
        r = fit(model, PARAMS[:2], chs, SETTINGS, diagnostics=False)
        return r.estimates

    jac_bias = jax.jacrev(estimates, argnums=0)(0.0, 0.4)
    jac_c = jax.jacrev(estimates, argnums=1)(0.0, 0.4)
    h = 1e-4
    fd_bias = (estimates(h, 0.4) - estimates(-h, 0.4)) / (2 * h)
    fd_c = (estimates(0.0, 0.4 + h) - estimates(0.0, 0.4 - h)) / (2 * h)
    np.testing.assert_allclose(jac_bias, fd_bias, rtol=1e-5)
    np.testing.assert_allclose(jac_c, fd_c, rtol=1e-5)
    # a bias and a shift of the fixed offset c act identically on a exp(-bt) + c
    np.testing.assert_allclose(jac_bias, -jac_c, rtol=1e-8)


def _system(mass, beta):
    L = 0.01
    valve = hj.UnifiedProportionalValve.symmetric(10e-6, L, 0.0)
    cyl = hj.DoubleActingCylinder.symmetric(5.8e-4, 40e-6, 0.05, beta, 0.0)
    return hj.ValveCylinderSystem(valve, cyl, hj.MassSpringDamper(mass, 2000.0), hj.Supply(1.6e7),
                                  hj.OpenLoop(hj.Sine(2e-4, 40.0)))


@pytest.mark.slow
def test_time_series_fit_through_the_kernel():
    """Recover the load mass and the bulk modulus from a simulated piston position
    (noiseless), through diffrax with forward-mode sensitivities."""
    ts = jnp.linspace(0.0, 0.02, 21)
    solver = hj.SolverSettings("tsit5", 1e-8, 1e-10, 20000)
    xp = hj.simulate(_system(20.0, 6.1e8), ts, solver).states[:, 0]
    channel = time_series_channel("x_p", ts, xp, 1e-7, solver, unit="m")
    params = [FitParameter("m", "load.mass", 1.0, 1e3, "log", "kg"),
              FitParameter("beta", "cylinder.bulk_modulus", 1e8, 1e10, "log", "Pa")]
    r = fit(_system(30.0, 4e8), params, [channel], FitSettings(1e-10, 1e-12, 100),
            diagnostics=False)  # (covariance is tested above; halves the compile time)
    assert bool(r.converged), r.message
    np.testing.assert_allclose(r.estimates, [20.0, 6.1e8], rtol=1e-5)


def test_summary_prints_each_misfit_with_its_channel_unit():
    """Two channels in different units: each rms line names its own unit, and its number is
    the rms of (prediction − observed) computed here from the fitted estimates."""
    y2 = Channel("y_kPa", predict_decay, T, OBS, SIGMA, unit="kPa")
    y1 = Channel("y_m", predict_decay, T, OBS, SIGMA, unit="m")
    r = fit(START, PARAMS, [y1, y2], SETTINGS)
    a, b, c = (float(v) for v in r.estimates)
    rms = float(np.sqrt(np.mean((a * np.exp(-b * np.asarray(T)) + c - np.asarray(OBS)) ** 2)))
    lines = r.summary().splitlines()
    assert f"  rms misfit y_m: {rms:.4g} m" in lines
    assert f"  rms misfit y_kPa: {rms:.4g} kPa" in lines
    assert r.as_dict()["channel_units"] == {"y_m": "m", "y_kPa": "kPa"}


def test_held_parameters_give_the_fit_of_the_others(decay_fit):
    # holding c is the two-parameter fit with c fixed, and scipy's least squares of
    # that two-parameter problem is the reference
    c_held = 0.5
    start = eqx.tree_at(lambda m: m.c, START, jnp.asarray(c_held))
    channels = [Channel("y", predict_decay, T, OBS, SIGMA)]
    r = fit(start, PARAMS, channels, SETTINGS, free=np.array([True, True, False]))
    # a held value may sit on its bound (an effect at its off value)
    on_bound = fit(eqx.tree_at(lambda m: m.c, START, jnp.asarray(10.0)), PARAMS, channels,
                   SETTINGS, free=np.array([True, True, False]))
    assert float(on_bound.estimates[2]) == 10.0

    def res(p):
        return (p[0] * np.exp(-p[1] * np.asarray(T)) + c_held - np.asarray(OBS)) / SIGMA

    ref = scipy.optimize.least_squares(res, [1.0, 0.5], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    np.testing.assert_allclose(np.asarray(r.estimates)[:2], ref.x, rtol=1e-7)
    assert float(r.estimates[2]) == c_held
    assert list(r.identifiable) == [True, True, False]
    assert int(r.rank) == 2
    part = r.restricted([0, 1])
    assert part.names == ("a", "b")
    jac = ref.jac
    cov = np.linalg.inv(jac.T @ jac) * float(np.sum(ref.fun ** 2)) / (T.size - 2)
    np.testing.assert_allclose(np.asarray(part.standard_errors), np.sqrt(np.diag(cov)),
                               rtol=1e-4)


@pytest.mark.parametrize("solver", ["levenberg_marquardt", "dogleg", "bfgs"])
def test_step_limit_stops_as_max_steps_does_in_the_same_program(solver):
    # a fit stopped by step_limit = k under a larger max_steps gives the fit with
    # max_steps = k: the same iterates, step count and "maximum number of steps"
    # result; two limits under one max_steps share one compiled program
    import equinox as eqx
    import jax.numpy as jnp

    from hydrajax.workflows.fitting import Channel, FitParameter, FitSettings, fit
    from hydrajax.workflows.fitting.solve import _fit_jit

    class Decay(eqx.Module):
        a: float
        k: float

    def curve(m, t):
        return m.a * jnp.exp(-m.k * t)

    t = jnp.linspace(0.0, 3.0, 40)
    y = np.asarray(curve(Decay(2.0, 1.3), t))
    params = [FitParameter("a", "a", 0.01, 100.0, "log", "1", 1.0),
              FitParameter("k", "k", 0.01, 100.0, "log", "1/s", 1.0)]
    channels = [Channel("y", curve, t, y, 1e-3)]
    start = Decay(0.05, 20.0)
    # (a least-squares solver, and a minimiser, which optimistix treats apart)
    base = dict(rtol=1e-12, atol=1e-14, covariance="sigma", solver=solver)
    short = fit(start, params, channels, FitSettings(max_steps=3, **base))
    assert not bool(short.converged) and int(short.num_steps) == 3
    before = _fit_jit._cached._cache_size()
    limited = [fit(start, params, channels, FitSettings(max_steps=200, step_limit=k, **base))
               for k in (3, 4)]
    assert _fit_jit._cached._cache_size() - before == 1
    assert int(limited[0].num_steps) == 3 and limited[0].message == short.message
    np.testing.assert_array_equal(np.asarray(limited[0].estimates), np.asarray(short.estimates))
    assert int(limited[1].num_steps) == 4
    full = fit(start, params, channels, FitSettings(max_steps=2000, **base))
    assert bool(full.converged)
    np.testing.assert_allclose(np.asarray(full.estimates), [2.0, 1.3], rtol=1e-8)
