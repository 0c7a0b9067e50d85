"""Saturation metrics: how much of the metric window a signal spends at a limit."""

from __future__ import annotations

import jax.numpy as jnp
import pydantic

from .base import AbstractMetric, MetricOptions, register_metric


class FractionAtLimitOptions(MetricOptions):
    """Options of ``fraction_at_limit``.

    Attributes:
        model: the model whose output is read.
        output: the signal (default ``x_v``, the commanded spool position [m]).
        limit: the limit, in the SI unit of ``output`` (for ``x_v``: the valve's
            spool stroke L [m]); > 0.
    """

    model: str
    output: str = "x_v"
    limit: float = pydantic.Field(gt=0)


def fraction_at_limit(signal, limit):
    """Share of the samples of ``signal`` with |signal| >= ``limit`` [-]."""
    return jnp.mean((jnp.abs(signal) >= limit).astype(float))


@register_metric("fraction_at_limit")
class FractionAtLimit(AbstractMetric):
    """Share of the window's samples with |y| >= limit [-]. For the commanded spool
    x_v and limit L: the share of time the valve is saturated (the valve opens no
    further than ±L, so it saturates exactly where the command reaches ±L)."""

    options = FractionAtLimitOptions

    def unit(self, opts, output_units):
        return "1"

    def needs(self, opts):
        return [(opts.model, opts.output)]

    def __call__(self, opts, signals):
        return fraction_at_limit(signals[(opts.model, opts.output)], opts.limit)

    def describe(self, opts):
        return f"share of the window with |{opts.output}| >= {opts.limit:g} of {opts.model}"
