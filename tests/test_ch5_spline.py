"""Cubic-spline reference trajectories: C², exact derivatives, end conditions."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from hydrajax import ParameterError
from hydrajax.components.inputs import CubicSplineSignal, Sine, time_derivatives
import hydrajax.workflows.bulk_modulus_robustness as robustness

T = np.array([0.0, 0.1, 0.3, 0.35, 0.6, 0.8, 1.0])
Y = np.array([0.0, 0.1, -0.05, 0.12, 0.0, -0.1, 0.0])
SCIPY_BC = {"natural": "natural", "periodic": "periodic", "clamped": ((1, 0.3), (1, -0.2))}


@eqx.filter_jit
def _derivs_jit(spline, ts):
    return jax.vmap(lambda t: jnp.stack(time_derivatives(spline, t, 3)))(ts)


def _derivs(spline, ts, order=3):
    """Derivatives 0..order at ts; one compilation per spline structure."""
    return np.asarray(_derivs_jit(spline, jnp.asarray(ts, float)))[:, : order + 1]


@pytest.mark.parametrize("boundary", ["natural", "clamped", "periodic"])
def test_matches_scipy_with_derivatives(boundary):
    s = CubicSplineSignal.through(T, Y, boundary, (0.3, -0.2))
    ref = CubicSpline(T, Y, bc_type=SCIPY_BC[boundary])
    ts = np.linspace(0.0, 1.0, 997)
    d = _derivs(s, ts)
    for n in range(4):
        scale = np.max(np.abs(ref(ts, n)))
        np.testing.assert_allclose(d[:, n], ref(ts, n), rtol=0, atol=1e-12 * scale)


def test_c2_at_knots_and_third_derivative_jumps():
    s = CubicSplineSignal.through(*robustness.SPLINE_KNOTS, boundary="periodic")
    knots = np.asarray(robustness.SPLINE_KNOTS[0])[1:-1]
    delta = 1e-7
    left = _derivs(s, knots - delta)
    right = _derivs(s, knots + delta)
    d3max = np.max(np.abs(_derivs(s, np.linspace(0, 1, 2001))[:, 3]))
    for n in range(3):  # s, s', s'' continuous: jumps only O(delta)
        bound = 3 * delta * np.max(np.abs(_derivs(s, np.linspace(0, 1, 2001))[:, n + 1]))
        assert np.max(np.abs(right[:, n] - left[:, n])) < bound
    # ... but it is a cubic spline, not C³: s''' jumps at the knots
    assert np.max(np.abs(right[:, 3] - left[:, 3])) > 0.1 * d3max


def test_derivatives_match_finite_differences():
    s = CubicSplineSignal.through(*robustness.SPLINE_KNOTS, boundary="periodic")
    ts = np.linspace(0.013, 0.987, 53)
    ts = ts[np.min(np.abs(ts[:, None] - np.asarray(robustness.SPLINE_KNOTS[0])[None, :]), axis=1) > 1e-3]
    h = 1e-5
    d = _derivs(s, ts, 2)
    plus, minus = _derivs(s, ts + h, 2), _derivs(s, ts - h, 2)
    for n in range(2):
        fd = (plus[:, n] - minus[:, n]) / (2 * h)
        np.testing.assert_allclose(d[:, n + 1], fd, rtol=0,
                                   atol=1e-7 * np.max(np.abs(d[:, n + 1])))


def test_periodic_wrap_is_c2():
    s = CubicSplineSignal.through(*robustness.SPLINE_KNOTS, boundary="periodic")
    ts = np.array([0.0, 0.123, 0.77])
    np.testing.assert_allclose(_derivs(s, ts + 3.0, 2), _derivs(s, ts, 2), atol=1e-9)
    eps = 1e-8
    end, start = _derivs(s, np.array([1.0 - eps]), 2), _derivs(s, np.array([eps]), 2)
    np.testing.assert_allclose(end, start, atol=1e-4)


def test_sine_derivatives_closed_form():
    sig = Sine(0.05, 10.0)
    w = 2 * np.pi * 10.0
    t = 0.0137
    d = [float(v) for v in time_derivatives(sig, t, 3)]
    expected = [0.05 * np.sin(w * t), 0.05 * w * np.cos(w * t), -0.05 * w**2 * np.sin(w * t),
                -0.05 * w**3 * np.cos(w * t)]
    np.testing.assert_allclose(d, expected, rtol=1e-13, atol=1e-15)


def test_differentiable_in_knot_values():
    def at(values):
        return CubicSplineSignal.through(T, values, "natural")(0.42)

    g = np.asarray(jax.grad(at)(jnp.asarray(Y)))
    h = 1e-6
    fd = np.array([(at(jnp.asarray(Y).at[i].add(h)) - at(jnp.asarray(Y).at[i].add(-h))) / (2 * h)
                   for i in range(len(Y))])
    np.testing.assert_allclose(g, fd, atol=1e-8)
    assert abs(g.sum() - 1.0) < 1e-12  # a spline reproduces constants: weights sum to 1


def test_bad_knots_are_named():
    with pytest.raises(ParameterError, match="CubicSplineSignal.*knot_times"):
        CubicSplineSignal.through([0.0, 0.2, 0.1], [0.0, 1.0, 0.0])
    with pytest.raises(ParameterError, match="knot_values.*periodic"):
        CubicSplineSignal.through([0.0, 0.5, 1.0], [0.0, 1.0, 0.5], "periodic")
    with pytest.raises(ValueError, match="boundary='cubic'"):
        CubicSplineSignal.through(T, Y, "cubic")
