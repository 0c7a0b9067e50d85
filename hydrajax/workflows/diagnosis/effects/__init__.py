"""The effect library: one module per candidate effect (names are part of the interface).

Each module's ``make(...)`` returns an effect-search
:class:`~hydrajax.workflows.effect_search.Effect` that declares its
parameters, their "off" value (the exact baseline), bounds and scaling.
System effects take the :class:`~hydrajax.workflows.diagnosis.rig.Rig`;
static-curve effects take a data scale; the rate effects of bench curves with a time
base also take the sample interval.
"""

from ...effect_search import Effect as Effect, EffectParameter as EffectParameter
from . import (
    coulomb_friction,
    cylinder_leakage,
    entrained_air,
    flow_meter_lag,
    hysteresis,
    input_lag,
    null_bias,
    pilot_leakage,
    port_capacitance,
    spool_dynamics,
    valve_lap,
    valve_leakage,
)

SYSTEM_EFFECTS = {
    "valve_leakage": valve_leakage.make,
    "valve_lap": valve_lap.make,
    "cylinder_leakage": cylinder_leakage.make,
    "coulomb_friction": coulomb_friction.make,
    "spool_dynamics": spool_dynamics.make,
    "entrained_air": entrained_air.make,
}

STATIC_EFFECTS = {
    "pilot_leakage": pilot_leakage.make,
    "null_bias": null_bias.make,
    "hysteresis": hysteresis.make,
}

#: Effects of bench curves logged at a known rate (rows in time order).
RATE_EFFECTS = {
    "input_lag": input_lag.make,
    "flow_meter_lag": flow_meter_lag.make,
    "port_capacitance": port_capacitance.make,
}


def system_effects(rig, names=None):
    """The system candidates for ``rig`` (all, or those named)."""
    names = list(SYSTEM_EFFECTS) if names is None else list(names)
    unknown = [n for n in names if n not in SYSTEM_EFFECTS]
    if unknown:
        raise ValueError(f"unknown system effect(s) {unknown}; expected some of "
                         f"{list(SYSTEM_EFFECTS)}")
    return [SYSTEM_EFFECTS[n](rig) for n in names]
