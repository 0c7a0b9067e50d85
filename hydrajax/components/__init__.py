"""Component models: pure equations over parameter pytrees, one per file."""

from .actuators.cylinder import DoubleActingCylinder as DoubleActingCylinder
from .controllers.base import AbstractController as AbstractController, OpenLoop as OpenLoop
from .inputs.base import AbstractSignal as AbstractSignal
from .inputs.constant import Constant as Constant
from .inputs.sine import Sine as Sine
from .loads.mass_spring_damper import MassSpringDamper as MassSpringDamper
from .orifice import orifice_pressure_factor as orifice_pressure_factor
from .saturation import saturation as saturation
from .supply import Supply as Supply
from .valves.base import AbstractValve as AbstractValve
from .valves.piecewise_linear import PiecewiseLinearValve as PiecewiseLinearValve
from .valves.proportional import UnifiedProportionalValve as UnifiedProportionalValve
from .valves.servo import LeakyServovalve as LeakyServovalve
