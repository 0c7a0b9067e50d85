"""Registry of per-scenario metric kinds (one module per family).

Generic kinds live here; a study registers its own from its package (e.g.
:mod:`hydrajax.workflows.bulk_modulus_robustness.metrics`)."""

from . import errors as errors  # noqa: F401  (registers its kinds)
from . import saturation as saturation  # noqa: F401  (fraction_at_limit)
from .base import (
    AbstractMetric as AbstractMetric,
    AbstractSystemMetric as AbstractSystemMetric,
    MetricOptions as MetricOptions,
    get_metric as get_metric,
    metric_names as metric_names,
    register_metric as register_metric,
)
