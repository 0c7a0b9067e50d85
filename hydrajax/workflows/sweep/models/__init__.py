"""Registry of model builders used by sweeps (one module per model family)."""

from . import valve_cylinder as valve_cylinder  # noqa: F401  (registers its builders)
from . import ch3 as ch3  # noqa: F401  (registers ch3_full, ch3_simplified)
from . import ch5 as ch5  # noqa: F401  (registers ch5_singular_perturbation, ch5_feedback_linearising, ch5_pid)
from .base import (
    REQUIRED as REQUIRED,
    AbstractModelBuilder as AbstractModelBuilder,
    ParamSpec as ParamSpec,
    get_model as get_model,
    model_names as model_names,
    register_model as register_model,
)
