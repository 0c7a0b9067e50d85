"""Error norms between two models' outputs, and simple signal norms."""

from __future__ import annotations

from typing import Literal

import jax.numpy as jnp

from .base import AbstractMetric, MetricOptions, register_metric


class RelativeErrorOptions(MetricOptions):
    """Options of ``relative_error``.

    Attributes:
        output: the output compared (e.g. ``"Q_L"``).
        model: the model whose output is tested (thesis: the detailed nonlinear model).
        reference: the model in the denominator (thesis: the simplified model).
        order: ``2`` (rms) or ``"inf"`` (maximum).
        reference_output: the reference model's output compared, where its name
            differs (a circuit's ``"valve.Q_L"`` against a plant's ``"Q_L"``);
            default ``output``.
    """

    output: str
    model: str
    reference: str
    order: Literal[2, "inf"]
    reference_output: str | None = None

    @property
    def compared(self) -> str:
        return self.output if self.reference_output is None else self.reference_output


@register_metric("relative_error")
class RelativeError(AbstractMetric):
    """e_p = [∫|y_model − y_ref|^p dt / ∫|y_ref|^p dt]^(1/p), p ∈ {2, ∞}
    (thesis Section 3.4 with y_model = Q_L,non and y_ref = Q_L,sim)."""

    options = RelativeErrorOptions

    def unit(self, opts, output_units):
        return "1"

    def needs(self, opts):
        return [(opts.model, opts.output), (opts.reference, opts.compared)]

    def __call__(self, opts, signals):
        y = signals[(opts.model, opts.output)]
        ref = signals[(opts.reference, opts.compared)]
        diff = jnp.abs(y - ref)
        if opts.order == "inf":
            return jnp.max(diff) / jnp.max(jnp.abs(ref))
        return jnp.sqrt(jnp.sum(diff**2) / jnp.sum(ref**2))

    def describe(self, opts):
        p = "∞" if opts.order == "inf" else "2"
        against = opts.reference if opts.reference_output is None else (
            f"{opts.reference} ({opts.reference_output})")
        return f"e_{p} of {opts.output}: {opts.model} against {against}"

    def symbol(self, opts):
        return "e_∞" if opts.order == "inf" else "e_2"


class SignalNormOptions(MetricOptions):
    """Options of ``max_abs``, ``rms``, ``minimum`` and ``maximum``: the ``output`` of ``model``."""

    output: str
    model: str


class _SignalNorm(AbstractMetric):
    """A norm of one model output over the window, in that output's unit."""

    options = SignalNormOptions

    def unit(self, opts, output_units):
        return output_units[opts.model].get(opts.output, "1")

    def needs(self, opts):
        return [(opts.model, opts.output)]


@register_metric("max_abs")
class MaxAbs(_SignalNorm):
    """max |y| over the window."""

    def __call__(self, opts, signals):
        return jnp.max(jnp.abs(signals[(opts.model, opts.output)]))

    def describe(self, opts):
        return f"max |{opts.output}| of {opts.model}"


@register_metric("rms")
class Rms(_SignalNorm):
    """√(mean y²) over the window."""

    def __call__(self, opts, signals):
        return jnp.sqrt(jnp.mean(signals[(opts.model, opts.output)] ** 2))

    def describe(self, opts):
        return f"rms of {opts.output} of {opts.model}"


@register_metric("minimum")
class Minimum(_SignalNorm):
    """min y over the window (a supply pressure's lowest value, a chamber's
    closest approach to cavitation)."""

    def __call__(self, opts, signals):
        return jnp.min(signals[(opts.model, opts.output)])

    def describe(self, opts):
        return f"minimum of {opts.output} of {opts.model}"


@register_metric("maximum")
class Maximum(_SignalNorm):
    """max y over the window."""

    def __call__(self, opts, signals):
        return jnp.max(signals[(opts.model, opts.output)])

    def describe(self, opts):
        return f"maximum of {opts.output} of {opts.model}"
