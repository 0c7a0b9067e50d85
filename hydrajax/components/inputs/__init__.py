"""Signals of time: spool commands and reference trajectories."""

from .base import AbstractSignal as AbstractSignal
from .constant import Constant as Constant
from .cubic_spline import CubicSplineSignal as CubicSplineSignal
from .derivatives import time_derivatives as time_derivatives
from .lagged_spline import LaggedSpline as LaggedSpline
from .piecewise_linear import PiecewiseLinearSignal as PiecewiseLinearSignal
from .sine import Sine as Sine
