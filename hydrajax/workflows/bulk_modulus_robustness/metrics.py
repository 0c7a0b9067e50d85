"""Tracking metrics: the last-period error and the free-response growth rate
(the definitions of :mod:`.tracking`), registered with the sweep engine."""

from __future__ import annotations

import jax.numpy as jnp
import pydantic

from ..sweep.metrics import AbstractMetric, MetricOptions, register_metric
from .tracking import window_growth


class WindowPeriodsOptions(MetricOptions):
    """Options of ``last_period_max_abs`` (and, with a bound, ``growth_per_period``).

    Attributes:
        model: the model whose output is read.
        output: the error signal (default ``tracking_error``).
        window_periods: periods in the metric window (= ``time.metric_periods``).
    """

    model: str
    output: str = "tracking_error"
    window_periods: int = pydantic.Field(ge=1)


def _per_period(y, periods):
    if y.shape[0] % periods:
        raise ValueError(f"window_periods={periods}: the metric window has {y.shape[0]} "
                         "samples, not a multiple of it; set window_periods = time.metric_periods")
    return y.reshape(periods, -1)


@register_metric("last_period_max_abs")
class LastPeriodMaxAbs(AbstractMetric):
    """max |y| over the last period of the window (steady-state tracking error)."""

    options = WindowPeriodsOptions

    def unit(self, opts, output_units):
        return output_units[opts.model].get(opts.output, "1")

    def needs(self, opts):
        return [(opts.model, opts.output)]

    def __call__(self, opts, signals):
        y = _per_period(signals[(opts.model, opts.output)], opts.window_periods)
        return jnp.max(jnp.abs(y[-1]))

    def describe(self, opts):
        return f"max |{opts.output}| of {opts.model} over the last period"


class GrowthOptions(WindowPeriodsOptions):
    """Options of ``growth_per_period``: as :class:`WindowPeriodsOptions`, with at
    least three window periods (two period differences to fit)."""

    window_periods: int = pydantic.Field(ge=3)


@register_metric("growth_per_period")
class GrowthPerPeriod(AbstractMetric):
    """σT: log growth per period of the free response in the error, from the period
    differences inside the window (:func:`.tracking.window_growth`,
    noise floor max(1e-12 m, 1e-4·max|e|, 1e-6·max|x_d|)). Negative: decaying;
    −inf: the free response decayed below the noise floor. Needs at least three
    window periods (two period differences)."""

    options = GrowthOptions

    def unit(self, opts, output_units):
        return "1"

    def needs(self, opts):
        return [(opts.model, opts.output), (opts.model, "reference")]

    def __call__(self, opts, signals):
        e = signals[(opts.model, opts.output)]
        xd = signals[(opts.model, "reference")]
        _per_period(e, opts.window_periods)
        return window_growth(e, xd, opts.window_periods, 1.0)

    def describe(self, opts):
        return f"growth per period of the free response in {opts.output} of {opts.model}"
