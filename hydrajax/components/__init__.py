"""Component models: pure equations over parameter pytrees, one per file."""

from .actuators.cylinder import DoubleActingCylinder as DoubleActingCylinder
from .controllers.base import AbstractController as AbstractController, OpenLoop as OpenLoop
from .controllers.feedback_linearising import (
    FeedbackLinearisingController as FeedbackLinearisingController,
)
from .controllers.nominal import NominalPlant as NominalPlant
from .controllers.singular_perturbation import (
    SingularPerturbationController as SingularPerturbationController,
)
from .inputs.base import AbstractSignal as AbstractSignal
from .inputs.constant import Constant as Constant
from .inputs.cubic_spline import CubicSplineSignal as CubicSplineSignal
from .inputs.derivatives import time_derivatives as time_derivatives
from .inputs.sine import Sine as Sine
from .loads.mass_spring_damper import MassSpringDamper as MassSpringDamper
from .orifice import orifice_pressure_factor as orifice_pressure_factor
from .saturation import saturation as saturation
from .supply import Supply as Supply
from .valves.base import AbstractValve as AbstractValve
from .valves.piecewise_linear import PiecewiseLinearValve as PiecewiseLinearValve
from .valves.lapped_leaky import LappedLeakyValve as LappedLeakyValve
from .valves.proportional import UnifiedProportionalValve as UnifiedProportionalValve
from .valves.servo import LeakyServovalve as LeakyServovalve
