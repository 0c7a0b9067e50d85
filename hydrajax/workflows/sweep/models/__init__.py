"""Registry of model builders used by sweeps (one module per model family).

The engine ships the generic open-loop families of :mod:`.valve_cylinder`; a
study registers its own builders from its own package (e.g.
:mod:`hydrajax.workflows.valve_accuracy.models`); the engine imports no study."""

from . import valve_cylinder as valve_cylinder  # noqa: F401  (registers its builders)
from .base import (
    REQUIRED as REQUIRED,
    AbstractModelBuilder as AbstractModelBuilder,
    Derived as Derived,
    ParamSpec as ParamSpec,
    get_model as get_model,
    model_names as model_names,
    register_model as register_model,
)
