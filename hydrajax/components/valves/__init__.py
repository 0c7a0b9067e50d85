"""Valve models: the unified proportional valve (Ch. 2–3), its piecewise-linear
simplification, the servovalve with internal leakage (Ch. 4) with its
identification from manufacturer data (Section 4.4), and the lapped valve with
null leakage of the diagnosis plant."""

from .base import AbstractValve as AbstractValve, CHAMBER_DIRECTION as CHAMBER_DIRECTION
from .identification import (
    LOAD_PRESSURE_RATIO_RANGE as LOAD_PRESSURE_RATIO_RANGE,
    LeakageParameters as LeakageParameters,
    identify_from_manufacturer_data as identify_from_manufacturer_data,
    leakage_gain_from_load_pressure as leakage_gain_from_load_pressure,
    load_pressure_at_null_opening as load_pressure_at_null_opening,
    null_opening_from_leakage as null_opening_from_leakage,
    rated_flow_gain as rated_flow_gain,
    synthetic_manufacturer_data as synthetic_manufacturer_data,
)
from .lapped_leaky import LappedLeakyValve as LappedLeakyValve
from .piecewise_linear import PiecewiseLinearValve as PiecewiseLinearValve
from .proportional import UnifiedProportionalValve as UnifiedProportionalValve
from .servo import (
    LeakyServovalve as LeakyServovalve,
    symmetric_internal_leakage as symmetric_internal_leakage,
    symmetric_leakage_shape as symmetric_leakage_shape,
    symmetric_load_pressure as symmetric_load_pressure,
)
