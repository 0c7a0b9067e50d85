"""Spool-position commands: open loop and feedback controllers."""

from .base import (
    AbstractController as AbstractController,
    AbstractTrackingController as AbstractTrackingController,
    OpenLoop as OpenLoop,
)
from .feedback_linearising import (
    FeedbackLinearisingController as FeedbackLinearisingController,
)
from .nominal import NominalPlant as NominalPlant
from .singular_perturbation import (
    SingularPerturbationController as SingularPerturbationController,
)
