"""Chapter 5 sweep extensions: builders and tracking metrics (no simulation)."""

import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax.systems.tracking_loop import TrackingLoop
from hydrajax.workflows import ch5, tracking
from hydrajax.workflows.sweep.metrics import get_metric
from hydrajax.workflows.sweep.models import get_model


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
    p["cylinder.bulk_modulus"] = 2 * ch5.NOMINAL_BULK_MODULUS
    sys = builder.build(p)
    assert isinstance(sys, TrackingLoop)
    assert builder.excitation_frequency(p) == ch5.SINE_FREQUENCY
    assert float(builder.derived(p)["beta_ratio"][0]) == 2.0
    y = sys.initial_state() + jnp.asarray([1e-3] + [0.0] * (sys.initial_state().shape[0] - 1))
    out = sys.outputs(0.0123, y)
    xd = float(ch5.sine_reference()(0.0123))
    assert float(out["tracking_error"]) == pytest.approx(float(y[0]) - xd, abs=1e-15)
    assert float(out["reference"]) == pytest.approx(xd, abs=1e-15)
    assert tracking.with_bulk_modulus(sys.plant if name == "ch5_pid" else sys,
                                      1.0) is not None
    p["reference.large_displacement"] = True
    assert builder.excitation_frequency(p) == 1.0 / ch5.SPLINE_PERIOD
