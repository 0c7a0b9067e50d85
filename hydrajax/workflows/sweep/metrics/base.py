"""Per-scenario metrics: scalar functions of saved output signals.

A metric kind is registered under a name with :func:`register_metric`. It
declares its options as a pydantic model (validated at configuration time,
unknown keys rejected), the signals it needs as ``(model, output)`` pairs, and
computes a scalar from those signals restricted to a window of whole periods
(uniformly sampled, endpoint excluded, so a plain mean is the time average).
A new kind is one new module.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping

import pydantic

from ...._registry import Registry


class MetricOptions(pydantic.BaseModel):
    """Base of metric option models: unknown keys are errors."""

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True)


class AbstractMetric(abc.ABC):
    """One kind of metric."""

    #: pydantic model of this kind's options.
    options: type[MetricOptions]
    #: unit of the metric value, given the options (``"1"`` for ratios).
    unit: Callable[[MetricOptions, Mapping[str, dict]], str]

    @abc.abstractmethod
    def needs(self, opts: MetricOptions) -> list[tuple[str, str]]:
        """The ``(model, output)`` signals this metric reads."""

    @abc.abstractmethod
    def __call__(self, opts: MetricOptions, signals: Mapping[tuple[str, str], object]):
        """The metric from window signals (each an array of shape (n_window,))."""

    def describe(self, opts: MetricOptions) -> str:
        return type(self).__name__

    def symbol(self, opts: MetricOptions) -> str:
        """How a person writes the metric (``"e_∞"``); ``""``: its configured name."""
        return ""


class AbstractSystemMetric(AbstractMetric):
    """A metric of a model's system itself, not of its simulated signals (a
    frequency response of the linearised system). ``evaluate`` is traced
    inside the scenario function, on the system the scenario builds; it may
    return an array along the dimensions of :meth:`extra_dims`."""

    def needs(self, opts):
        return []

    def __call__(self, opts, signals):
        raise TypeError(f"{type(self).__name__} is evaluated on the system, not on signals")

    @abc.abstractmethod
    def model(self, opts: MetricOptions) -> str:
        """The model whose system is evaluated."""

    @abc.abstractmethod
    def evaluate(self, opts: MetricOptions, system):
        """The metric (a scalar, or an array along ``extra_dims``)."""

    def extra_dims(self, name: str, opts: MetricOptions) -> dict[str, tuple]:
        """Extra dimensions of the value: dim name → (coordinate values, unit,
        description). None by default (a scalar)."""
        return {}


#: The metric kinds by name.
METRICS: Registry[AbstractMetric] = Registry("metric kind")
#: Class decorator: register a metric class (instantiated without arguments) under a name.
register_metric = METRICS.register_class
get_metric = METRICS.__getitem__
metric_names = METRICS.names
