"""Registry of per-scenario metric kinds (one module per family)."""

from . import errors as errors  # noqa: F401  (registers its kinds)
from . import saturation as saturation  # noqa: F401  (fraction_at_limit)
from . import tracking as tracking  # noqa: F401  (last_period_max_abs, growth_per_period)
from .base import (
    AbstractMetric as AbstractMetric,
    MetricOptions as MetricOptions,
    get_metric as get_metric,
    metric_names as metric_names,
    register_metric as register_metric,
)
