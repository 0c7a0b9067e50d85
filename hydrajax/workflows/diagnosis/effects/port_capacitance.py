"""port_capacitance (blocked-port curves with a time base): each blocked control port is
a chamber of capacitance C = V/β, C dP_i/dt = Q_iS − Q_iR (continuity, eqs. 2.6–2.7
with a fixed volume). Near null every land is a leakage path and the port time
constant C/(∂Q/∂P) is long: the port pressures lag the spool, and the supply land
of the port being filled passes more than its steady leakage. The leakage peak then
rises and moves along the sweep the faster the sweep (the ±5 mA bench sweeps)."""

from ...effect_search import Effect, EffectParameter


def make(leakage_scale, pressure_difference, sample_interval):
    """``leakage_scale``: typical leakage [m³/s]; ``pressure_difference``: P_S − P_R [Pa];
    ``sample_interval``: time between rows [s]. The typical C gives a port time
    constant of about 100 rows at that leakage conductance."""
    typical = 100 * sample_interval * leakage_scale / pressure_difference
    return Effect("port_capacitance", "compliance C = V/beta of each blocked control port",
                  (EffectParameter("C", "port_capacitance", 0.0, 0.0, None, typical, "m^3/Pa",
                                   0.1 * typical),))
