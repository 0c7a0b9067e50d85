"""Counterbalance (pilot-assisted load-holding) valve with its integral check valve."""

from typing import ClassVar

import equinox as eqx
from jaxtyping import ArrayLike

from ..._checks import check_fields
from ..orifice import orifice_pressure_factor
from ._opening import pressure_opening
from .base import AbstractElement, scalars


class CounterbalanceValve(AbstractElement):
    """Holds an overrunning load: the relief path from the load port to the
    valve port opens when the load pressure, assisted by the pilot pressure
    times the pilot ratio r, reaches the setting,

        s = clip((P_load + r·P_pilot − p_set)/Δp_o, 0, 1),   Q = K s φ(P_load − P_valve)

    (the pilot-assisted relief characteristic of a counterbalance valve;
    Merritt, *Hydraulic Control Systems*, 1967, and catalogue data), and the
    integral check valve passes free flow back to the load (lifting):

        Q_check = K_c clip((P_valve − P_load − p_c)/Δp_o, 0, 1) φ(P_valve − P_load).

    r = 0 is a plain pressure-relief (load-holding) valve; a pilot-operated
    check valve is the limit of a small Δp_o.

    Ports: ``load`` (the cylinder chamber it holds), ``valve`` (towards the
    directional valve), ``pilot`` (the opposite chamber or line; no flow).

    Attributes:
        ports: the nodes at (load, valve, pilot).
        flow_coefficient: K, relief path fully open [m³/(s·Pa^½)] (> 0).
        setting: p_set [Pa] (> 0).
        pilot_ratio: r [-] (>= 0).
        opening_range: Δp_o [Pa] (> 0).
        check_coefficient: K_c, check path fully open [m³/(s·Pa^½)] (> 0).
        check_cracking_pressure: p_c [Pa] (>= 0).
    """

    ports: tuple[str, ...] = eqx.field(static=True)
    flow_coefficient: ArrayLike
    setting: ArrayLike
    pilot_ratio: ArrayLike
    opening_range: ArrayLike = 1.0e6
    check_coefficient: ArrayLike = None
    check_cracking_pressure: ArrayLike = 2.0e5

    port_roles: ClassVar[tuple[str, ...]] = ("load", "valve", "pilot")
    units: ClassVar[dict] = {"flow_coefficient": "m^3/(s Pa^0.5)", "setting": "Pa",
                             "pilot_ratio": "1", "opening_range": "Pa",
                             "check_coefficient": "m^3/(s Pa^0.5)",
                             "check_cracking_pressure": "Pa"}

    def __check_init__(self):
        check_fields(self, positive=("flow_coefficient", "setting", "opening_range",
                                     "check_coefficient"),
                     nonnegative=("pilot_ratio", "check_cracking_pressure"))

    def __init__(self, ports, flow_coefficient, setting, pilot_ratio, opening_range=1.0e6,
                 check_coefficient=None, check_cracking_pressure=2.0e5):
        self.ports = tuple(ports)
        self.flow_coefficient = flow_coefficient
        self.setting = setting
        self.pilot_ratio = pilot_ratio
        self.opening_range = opening_range
        self.check_coefficient = flow_coefficient if check_coefficient is None else check_coefficient
        self.check_cracking_pressure = check_cracking_pressure

    def flows(self, pressures):
        """(relief flow load → valve, check flow valve → load) [m³/s]."""
        p_load, p_valve, p_pilot = pressures[0], pressures[1], pressures[2]
        s = pressure_opening(p_load + self.pilot_ratio * p_pilot - self.setting,
                             self.opening_range)
        relief = self.flow_coefficient * s * orifice_pressure_factor(p_load - p_valve)
        rise = p_valve - p_load
        sc = pressure_opening(rise - self.check_cracking_pressure, self.opening_range)
        check = self.check_coefficient * sc * orifice_pressure_factor(rise)
        return relief, check

    def rates(self, t, pressures, z):
        relief, check = self.flows(pressures)
        q = relief - check  # net load → valve
        return scalars(-q, q, 0.0), z

    def outputs(self, t, pressures, z):
        relief, check = self.flows(pressures)
        return {"Q": relief - check}

    output_units: ClassVar[dict] = {"Q": "m^3/s"}
