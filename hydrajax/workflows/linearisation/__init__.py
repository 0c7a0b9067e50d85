"""Linearisation: operating points, (A, B, C, D) by autodiff, poles, frequency responses."""

from .linearise import (
    LinearModel as LinearModel,
    OperatingPointError as OperatingPointError,
    equilibrium as equilibrium,
    linearise as linearise,
)
from .paths import get_path as get_path, set_path as set_path
