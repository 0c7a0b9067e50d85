"""The circuit layer: every element against a closed form, the assembly against
independent right-hand sides (scipy, plain numpy), and the Chapter 3 plant and
Chapter 5 loops, which are built from it."""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import independent_circuit as ic
from hydrajax.components import (
    Constant,
    DoubleActingCylinder,
    MassSpringDamper,
    OpenLoop,
    Sine,
    Supply,
    UnifiedProportionalValve,
)
from hydrajax.components.circuit import (
    CheckValve,
    CompensatedPump,
    CounterbalanceValve,
    CylinderActuator,
    DirectionalValve,
    FixedDisplacementPump,
    FixedOrifice,
    Fluid,
    GasAccumulator,
    HydraulicMotor,
    Line,
    Node,
    PressureSource,
    ReliefValve,
)
from hydrajax.components.loads.rotary_inertia import RotaryInertia
from hydrajax.kernel.simulate import simulate
from hydrajax.kernel.solver import SolverSettings
from hydrajax.kernel.status import Status
from hydrajax.systems import Circuit, CircuitError, ValveCylinderSystem

TIGHT = SolverSettings("tsit5", 1e-9, 1e-10, 400_000)
OIL = Fluid(1.5e9)
TANK = {"tank": PressureSource(0.0)}


def _final(circuit, t1, settings=TIGHT, n=2):
    r = simulate(circuit, jnp.linspace(0.0, t1, n), settings)
    assert int(r.status[()]) == Status.SUCCESS, Status(int(r.status)).message
    return r


def _pump(q, ports=("tank", "S"), **kw):
    """A pump delivering q [m³/s] at 100 rad/s."""
    return FixedDisplacementPump(ports, q / 100.0, 100.0, **kw)


# -- closed forms, one element at a time ----------------------------------------

def test_pump_delivers_displacement_times_speed_less_its_leak():
    pump = FixedDisplacementPump(("a", "b"), 2.0e-6, 150.0, 1.0e-12)
    q_in, q_out = pump.rates(0.0, jnp.array([1.0e5, 8.0e6]), jnp.zeros(0))[0]
    expected = 2.0e-6 * 150.0 - 1.0e-12 * (8.0e6 - 1.0e5)
    assert float(q_out) == pytest.approx(expected, rel=1e-14)
    assert float(q_in) == pytest.approx(-expected, rel=1e-14)


def test_relief_valve_settles_on_its_static_characteristic():
    """Pump Q into a node relieved at p_c with gradient G: P → p_c + Q/G, with
    and without the poppet lag."""
    q, pc, g = 1.0e-4, 10.0e6, 1.0e-10
    for tau in (None, 2e-3):
        c = Circuit({"S": Node(OIL, 0.0, 2.0e-4)},
                    {"pump": _pump(q), "relief": ReliefValve(("S", "tank"), pc, g, tau)},
                    rated_pressure=12e6, sources=TANK)
        r = _final(c, 1.0)
        assert float(r.final_state[0]) == pytest.approx(pc + q / g, rel=1e-6)
        assert float(r.outputs["relief.Q"][-1]) == pytest.approx(q, rel=1e-6)


def test_check_valve_fully_open_drops_the_orifice_pressure():
    """Past full opening, Q = K√Δp: Δp = (Q/K)²; below cracking it passes nothing."""
    k, q = 2.0e-7, 1.0e-4
    valve = CheckValve(("S", "tank"), k, cracking_pressure=1.0e5, opening_range=5.0e4)
    c = Circuit({"S": Node(OIL, 0.0, 1.0e-5)}, {"pump": _pump(q), "check": valve},
                rated_pressure=1e6, sources=TANK)
    r = _final(c, 0.2)
    assert float(r.final_state[0]) == pytest.approx((q / k) ** 2, rel=1e-6)
    assert float(valve.flow(jnp.array([0.99e5, 0.0]))) == 0.0
    assert float(valve.flow(jnp.array([0.0, 5.0e5]))) == 0.0  # no reverse flow


def test_accumulator_gas_obeys_the_polytropic_law_and_its_compliance_is_the_derivative():
    """p V_g^n = const above the precharge (P − p_0 >> w, the floor's width)."""
    acc = GasAccumulator(("S",), 1.0e-3, 5.0e6, 1.4)
    p = jnp.array([6.0e6, 9.0e6, 20.0e6])
    vg = jax.vmap(lambda x: acc.gas_state(x)[0])(p)
    pa = p + 101325.0
    invariant = pa * vg ** 1.4
    expected = (5.0e6 + 101325.0) * 1.0e-3 ** 1.4
    np.testing.assert_allclose(invariant, expected, rtol=1e-12)
    dv = jax.vmap(jax.grad(acc.fluid_volume))(p)
    c = jax.vmap(lambda x: acc.port_compliances(x[None])[0])(p)
    np.testing.assert_allclose(c, dv, rtol=1e-12)
    assert float(acc.port_compliances(jnp.array([4.0e6]))[0]) < 1e-40  # empty below p_0


def test_charging_an_accumulator_conserves_the_pumped_volume():
    """Pump Q for time T into a node (V, β) with an accumulator (isothermal):
    Q T = V (P − P_0)/β + V_f(P); P solved here by bisection."""
    q, t1, v, p_start = 5.0e-5, 2.0, 2.0e-4, 1.0e5
    v0, p0, pa = 1.0e-3, 4.0e6, 101325.0
    c = Circuit({"S": Node(OIL, p_start, v)},
                {"pump": _pump(q), "acc": GasAccumulator(("S",), v0, p0, 1.0)},
                rated_pressure=20e6, sources=TANK)
    r = _final(c, t1)

    def fluid(p):  # isothermal gas, pressure floored smoothly at p0 (width 1e4 Pa)
        floored = p0 + 1e4 * np.logaddexp(0.0, (p - p0) / 1e4)
        return v0 * (1 - (p0 + pa) / (floored + pa))

    def balance(p):
        return v * (p - p_start) / 1.5e9 + fluid(p) - q * t1

    expected = brentq(balance, p0, 30e6, xtol=1e-6, rtol=1e-14)
    assert float(r.final_state[0]) == pytest.approx(expected, rel=1e-6)
    assert float(r.outputs["acc.V_fluid"][-1]) == pytest.approx(fluid(expected), rel=1e-5)


def test_motor_steady_speed_and_pressure_follow_from_displacement_and_damping():
    """Pump Q into a leak-free motor with viscous load b: ω = Q/D and D Δp = b ω,
    so Δp = b Q/D²; the torque output is D·Δp (= D_rev·Δp/2π)."""
    q, d, b = 1.0e-4, 2.0e-6, 0.05
    motor = HydraulicMotor(("S", "tank"), d, RotaryInertia(1.0e-4, b))
    c = Circuit({"S": Node(OIL, 0.0, 1.0e-4)}, {"pump": _pump(q), "motor": motor},
                rated_pressure=5e6, sources=TANK)
    r = _final(c, 3.0)
    omega = float(r.final_state[c.state_index("motor.omega")])
    assert omega == pytest.approx(q / d, rel=1e-6)
    assert float(r.final_state[0]) == pytest.approx(b * q / d ** 2, rel=1e-6)
    d_rev = 2 * math.pi * d
    assert float(r.outputs["motor.T"][-1]) == pytest.approx(
        d_rev * float(r.final_state[0]) / (2 * math.pi), rel=1e-12)


def test_compensated_pump_settles_where_its_flow_meets_the_load():
    """Into an orifice K: ε D ω = K √P with ε = (p_set − P)/Δp_r on the ramp."""
    dmax, w, pset, band, k = 1.0e-6, 150.0, 15.0e6, 1.0e6, 2.0e-8
    pump = CompensatedPump(("tank", "S"), dmax, w, pset, band, 5e-3)
    c = Circuit({"S": Node(OIL, 0.0, 1.0e-3)}, {"pump": pump,
                                                "load": FixedOrifice(("S", "tank"), k)},
                rated_pressure=16e6, sources=TANK)
    r = _final(c, 2.0)
    expected = brentq(lambda p: (pset - p) / band * dmax * w - k * math.sqrt(p),
                      pset - band, pset, xtol=1e-6)
    assert float(r.final_state[0]) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("segments", [4, 16])
def test_closed_line_resonates_at_the_lumped_chain_frequency(segments):
    """A line fed at constant pressure and closed at the far end: the lowest
    eigenfrequency of the linearised circuit is (c N/(π ℓ)) sin(π/(4N)) for N
    lumped segments, which tends to the quarter-wave value c/(4ℓ)."""
    length, fluid = 3.0, Fluid(1.5e9, 870.0)
    line = Line(("supply", "end"), fluid, length, 0.01, viscosity=0.0, segments=segments)
    c = Circuit({"end": Node(fluid, 5e6, 0.0)}, {"line": line}, rated_pressure=10e6,
                sources={"supply": PressureSource(5e6)})
    a = jax.jacfwd(lambda y: c.vector_field(0.0, y))(c.initial_state())
    f1 = np.min(np.abs(np.linalg.eigvals(np.asarray(a)).imag)) / (2 * math.pi)
    cw = math.sqrt(1.5e9 / 870.0)
    assert f1 == pytest.approx(cw * segments / (math.pi * length)
                               * math.sin(math.pi / (4 * segments)), rel=1e-9)
    quarter = cw / (4 * length)
    assert abs(f1 / quarter - 1) < 0.03 / segments  # the chain's error ~ (π/4N)²/6


def test_counterbalance_valve_holds_the_load_until_piloted():
    """A vertical load m g on the rod side... held: the load chamber settles at
    m g/A_2 < p_set and the piston stays; with the pilot at r·P_pilot above the
    setting, the relief path opens."""
    area, m, g = 1.0e-3, 500.0, 9.81
    cyl = DoubleActingCylinder.symmetric(area, 1.0e-3, 0.4, None, viscous_friction=2.0e3)
    act = CylinderActuator(("cap", "rod"), cyl, MassSpringDamper(m),
                           external_force=Constant(-m * g), initial_position=0.0)
    cbv = CounterbalanceValve(("cap", "line", "rod"), 1.0e-7, setting=8.0e6,
                              pilot_ratio=3.0)
    c = Circuit({"cap": Node(OIL, m * g / area), "rod": Node(OIL, 0.0, 1e-5),
                 "line": Node(OIL, 0.0, 1e-5)},
                {"load": act, "cbv": cbv, "vent": FixedOrifice(("line", "tank"), 1e-7),
                 "rod_vent": FixedOrifice(("rod", "tank"), 1e-7)},
                rated_pressure=20e6, sources=TANK)
    r = _final(c, 1.0)
    assert abs(float(r.final_state[c.state_index("load.x_p")])) < 1e-9
    assert float(r.final_state[0]) == pytest.approx(m * g / area, rel=1e-9)
    # piloted: r·P_pilot lifts P_load + r P_pilot over the setting by Δp_o
    relief, _ = cbv.flows(jnp.array([m * g / area, 0.0, (8.0e6 + 1.0e6) / 3.0]))
    assert float(relief) == pytest.approx(1.0e-7 * math.sqrt(m * g / area), rel=1e-12)


def test_a_cavitating_node_is_floored_at_vapour_pressure_and_reported():
    """A pump drawing from a closed node: the node falls to the vapour pressure,
    stays there, and its cavitating output says so."""
    fluid = Fluid(1.5e9, vapour_pressure=-0.95e5)
    c = Circuit({"suction": Node(fluid, 0.0, 1e-4), "S": Node(OIL, 0.0, 1e-4)},
                {"pump": _pump(1e-5, ("suction", "S")),
                 "load": FixedOrifice(("S", "tank"), 1e-8)},
                rated_pressure=5e6, sources=TANK)
    r = _final(c, 0.1, n=11)
    p = np.asarray(r.states[:, 0])
    assert np.all(p >= -0.95e5 * (1 + 1e-6))
    assert p[-1] == pytest.approx(-0.95e5, rel=1e-6)
    assert float(r.outputs["suction.cavitating"][-1]) == 1.0
    assert float(r.outputs["S.cavitating"][-1]) == 0.0


# -- mass conservation -----------------------------------------------------------

def test_valves_store_no_fluid_and_the_cylinder_only_what_its_chambers_swept():
    """Σ flows into the ports is 0 for every element that holds no fluid; for
    the cylinder it is −d(V_1 + V_2)/dt; for a line, minus the rate of the
    fluid it compresses."""
    key = jax.random.PRNGKey(0)
    p = jax.random.uniform(key, (4,), minval=0.0, maxval=20e6)
    valve = UnifiedProportionalValve(2e-5, 1e-3, jnp.array([1e-5, -2e-5]),
                                     jnp.array([3e-5, 0.0]))
    for el in (DirectionalValve(("P", "T", "A", "B"), valve, Constant(4e-4)),
               FixedOrifice(("a", "b"), 1e-7), CheckValve(("a", "b"), 1e-7),
               ReliefValve(("a", "b"), 5e6, 1e-10),
               CounterbalanceValve(("a", "b", "c"), 1e-7, 8e6, 3.0),
               FixedDisplacementPump(("a", "b"), 1e-6, 100.0, 1e-12)):
        q, _ = el.rates(0.0, p[:len(el.port_roles)], el.initial_internal_state(p))
        assert abs(float(jnp.sum(q))) <= 1e-15 * float(jnp.max(jnp.abs(q)) + 1e-30), el
    cyl = DoubleActingCylinder(jnp.array([2e-3, 1e-3]), jnp.array([5e-4, 4e-4]), 0.3, None,
                               1e-12)
    act = CylinderActuator(("A", "B"), cyl, MassSpringDamper(20.0))
    z = jnp.array([0.05, 0.3])
    q, dz = act.rates(0.0, p[:2], z)
    _, dvol = jax.jvp(act.port_volumes, (z,), (dz,))
    assert float(jnp.sum(q)) == pytest.approx(-float(jnp.sum(dvol)), rel=1e-12)
    line = Line(("a", "b"), OIL, 2.0, 0.01, segments=3)
    z = line.initial_internal_state(p[:2]) + jnp.array([1e-4, 2e-4, 3e-4, 1e5, -1e5])
    q, dz = line.rates(0.0, p[:2], z)
    stored = line.area * line.segment_length / 1.5e9 * jnp.sum(dz[3:])
    assert float(jnp.sum(q)) == pytest.approx(-float(stored), rel=1e-12)


def test_the_assembly_sums_every_port_into_its_node():
    """``node_balance`` against a plain-Python sum of each element's own port
    flows, by port name, on a circuit whose ports land out of node order, with
    gaps, on sources, and twice on one node (an orifice from c to c passes
    nothing); the compliance V/β (+ the accumulator's C on node b only)."""
    nodes = {"a": Node(OIL, 3e6, 1e-4), "b": Node(Fluid(1.2e9), 5e6, 2e-4),
             "c": Node(OIL, 1e6, 3e-4)}
    elements = {"ca": FixedOrifice(("c", "a"), 2e-8), "cc": FixedOrifice(("c", "c"), 1e-8),
                "pump": _pump(1e-4, ports=("tank", "b")),
                "cb": CounterbalanceValve(("c", "tank", "a"), 1e-7, 2e6, 3.0),
                "acc": GasAccumulator(("b",), 1e-4, 4e6, 1.4, 1e5),
                "bc": CheckValve(("b", "c"), 3e-8)}
    circ = Circuit(nodes, elements, rated_pressure=2e7, sources=TANK)
    y = circ.initial_state()
    inflow, compliance, _ = circ.node_balance(0.0, y)
    pressure = {"a": 3e6, "b": 5e6, "c": 1e6, "tank": 0.0}
    want = dict.fromkeys(["a", "b", "c", "tank"], 0.0)
    extra = dict.fromkeys(want, 0.0)
    for el in elements.values():
        ports = el.ports
        q, _ = el.rates(0.0, jnp.asarray([pressure[n] for n in ports]),
                        el.initial_internal_state(jnp.asarray([pressure[n] for n in ports])))
        c = el.port_compliances(jnp.asarray([pressure[n] for n in ports]))
        for j, n in enumerate(ports):
            want[n] += float(q[j])
            extra[n] += 0.0 if c is None else float(c[j])
    got = dict(zip(circ.node_order + circ.source_order, np.asarray(inflow)))
    for n in want:
        assert got[n] == pytest.approx(want[n], rel=1e-14, abs=1e-20), n
    assert extra["b"] > 0 and extra["a"] == extra["c"] == 0.0
    np.testing.assert_allclose(compliance, [1e-4 / 1.5e9, 2e-4 / 1.2e9 + extra["b"],
                                            3e-4 / 1.5e9], rtol=1e-14)


def test_entrained_air_softens_a_node_by_its_law_and_zero_air_is_exactly_none():
    """A closed node fed at q: dP/dt = β_eff(P) q / V with 1/β_eff = 1/β +
    X/max(P, P_floor). The air content as a number or as an array gives the same
    rate; X = 0 as the number (no law computed) and as an array (the law with
    X = 0) give β q / V, to the last bit."""
    beta, q, volume = 1.5e9, 1e-4, 2e-4

    def rate(air, p):
        c = Circuit({"S": Node(Fluid(beta, air_content=air), p, volume)}, {"pump": _pump(q)},
                    rated_pressure=2e7, sources=TANK)
        return float(jax.jit(lambda y: c.vector_field(0.0, y))(c.initial_state())[0])

    for p in (5e6, 5e4):  # above and below the floor P_floor = 1e5 Pa
        want = q / volume / (1 / beta + 2e-3 / max(p, 1e5))
        assert rate(2e-3, p) == pytest.approx(want, rel=1e-13)
        assert rate(jnp.asarray(2e-3), p) == pytest.approx(want, rel=1e-13)
    assert rate(0.0, 5e6) == rate(jnp.asarray(0.0), 5e6)
    assert rate(0.0, 5e6) == pytest.approx(beta * q / volume, rel=1e-15)
    assert Fluid(beta, air_content=jnp.asarray(0.0)).entrains_air
    assert not Fluid(beta).entrains_air and not Fluid(beta, vapour_pressure=-np.inf).has_floor


# -- the assembly against an independent right-hand side ------------------------

def _supply_side():
    P = ic.P
    fluid = Fluid(P["beta"], P["rho"])
    line = Line(("S", "L"), fluid, P["length"], P["diameter"], P["mu"], P["segments"])
    return Circuit(
        {"S": Node(fluid, P["p0"], P["v_s"]), "L": Node(fluid, P["p0"], P["v_l"])},
        {"pump": FixedDisplacementPump(("tank", "S"), P["displacement"], P["speed"],
                                       P["pump_leak"]),
         "relief": ReliefValve(("S", "tank"), P["cracking"], P["gradient"], P["tau"]),
         "acc": GasAccumulator(("S",), P["gas_volume"], P["precharge"], P["n"], P["p_atm"]),
         "line": line,
         "out": FixedOrifice(("L", "tank"), P["k_out"])},
        rated_pressure=12e6, sources=TANK)


def test_supply_circuit_matches_an_independent_solve_ivp():
    """Pump, relief valve with poppet lag, accumulator, 3-segment line and a
    load orifice, through charging, accumulator precharge and relief cracking."""
    c = _supply_side()
    order = ["S", "L", "relief.Q_r", "line.Q_1", "line.Q_2", "line.Q_3", "line.p_1",
             "line.p_2"]
    assert sorted(c.state_names) == sorted(order)
    perm = [c.state_index(n) for n in order]
    np.testing.assert_allclose(np.asarray(c.initial_state())[perm], ic.initial_state())
    ts = np.linspace(0.0, 2.5, 11)
    ref = solve_ivp(ic.rhs, (0.0, 2.5), ic.initial_state(), method="LSODA", t_eval=ts,
                    rtol=1e-10, atol=1e-12)
    assert ref.success
    r = simulate(c, jnp.asarray(ts), TIGHT)
    assert int(r.status) == Status.SUCCESS
    got = np.asarray(r.states)[:, perm]
    assert ref.y[0, -1] > ic.P["cracking"]  # the relief valve has cracked
    np.testing.assert_allclose(got[:, :2], ref.y[:2].T, rtol=1e-6, atol=10.0)
    np.testing.assert_allclose(got[:, 2], ref.y[2], rtol=1e-5, atol=1e-9)


# -- the Chapter 3 plant, built from the circuit layer ---------------------------

@pytest.mark.parametrize("lap, leakage, coulomb", [(0.0, 0.0, 0.0), (-3e-5, 2e-12, 200.0),
                                                    (1e-4, 0.0, 50.0)])
def test_chapter3_plant_against_an_independent_right_hand_side(lap, leakage, coulomb):
    """``ValveCylinderSystem`` (the valve and cylinder elements between two chamber
    nodes) against the plain-numpy right-hand side of ``tests/independent_rig.py``
    (eqs. 2.3–2.9 written out there, sharing no code with hydrajax) at random
    states and times, in the thesis's state order, for a zero, an overlapped and an
    underlapped valve with cross-port leakage and smoothed Coulomb friction."""
    import independent_rig as ir

    r = ir.RIG
    sig = Sine(0.6 * r["L"], 7.0)
    hidden = {"valve_lap": {"lap": lap}, "cylinder_leakage": {"R_ip": leakage},
              "coulomb_friction": {"mu": coulomb}}
    f = ir._rhs(r, ir.FRICTION_VELOCITY, hidden, lambda t: 0.6 * r["L"] * math.sin(14 * math.pi * t))
    cyl = DoubleActingCylinder.symmetric(r["A1"], 2 * r["V10"], r["stroke"], r["beta"], leakage,
                                         coulomb_friction=coulomb,
                                         friction_velocity=ir.FRICTION_VELOCITY)
    system = ValveCylinderSystem(UnifiedProportionalValve.symmetric(r["alpha"], r["L"], lap),
                                 cyl, MassSpringDamper(r["m"], r["b"], r["k"]),
                                 Supply(r["PS"], r["PR"]), OpenLoop(sig))
    field = jax.jit(lambda t, y: system.vector_field(t, y))
    rng = np.random.default_rng(7)
    for _ in range(8):
        y = np.array([rng.uniform(-0.09, 0.09), rng.uniform(-0.2, 0.2),
                      rng.uniform(0.5e6, 9.5e6), rng.uniform(0.5e6, 9.5e6)])
        t = float(rng.uniform(0.0, 0.3))
        want = np.asarray(f(t, [*y, 0.0])[:4])
        got = np.asarray(field(t, jnp.asarray(y)))
        scale = np.asarray(system.state_scale())
        # rates compared on the kernel's scaled states, relative to their size
        np.testing.assert_allclose(got / scale, want / scale, rtol=1e-12,
                                   atol=1e-12 * float(np.max(np.abs(want / scale))))


def test_chapter3_plant_in_the_circuits_state_order_takes_the_same_steps():
    """``valve_cylinder_circuit`` (states P_1, P_2, x_p, ẋ_p) and
    ``ValveCylinderSystem`` (x_p, ẋ_p, P_1, P_2, the thesis's order) are the same
    equations: the same accepted steps to the same states, up to rounding."""
    from hydrajax.systems import valve_cylinder_circuit

    valve = UnifiedProportionalValve.symmetric(2.0e-5, 1e-3, 1e-5)
    sig = Sine(5e-4, 5.0)
    load = MassSpringDamper(10.0)
    cyl = DoubleActingCylinder.symmetric(1e-3, 4e-4, 0.2, 1.2e9, 1e-12, viscous_friction=100.0)
    ref = ValveCylinderSystem(valve, cyl, load, Supply(7e6), OpenLoop(sig),
                              initial_pressures=jnp.array([3e6, 3.5e6]))
    circ = valve_cylinder_circuit(valve, cyl, load, Supply(7e6), sig,
                                  initial_pressures=jnp.array([3e6, 3.5e6]))
    ts = jnp.linspace(0.0, 0.4, 41)
    settings = SolverSettings("tsit5", 1e-8, 1e-9, 100_000)
    a, b = simulate(ref, ts, settings), simulate(circ, ts, settings)
    perm = [circ.state_index(n) for n in ("cylinder.x_p", "cylinder.v_p", "chamber_1",
                                          "chamber_2")]
    assert int(a.num_steps) == int(b.num_steps)
    scale = np.asarray(ref.state_scale())
    np.testing.assert_allclose(np.asarray(b.states)[:, perm] / scale, np.asarray(a.states) / scale,
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.outputs["valve.Q_A"], a.outputs["Q_1"], rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(-b.outputs["valve.Q_B"], a.outputs["Q_2"], rtol=1e-8, atol=1e-15)


# -- structure errors -----------------------------------------------------------

def test_structure_errors_name_the_element_port_and_node():
    orifice = FixedOrifice(("S", "nowhere"), 1e-7)
    with pytest.raises(CircuitError, match=r"element 'out' port 'b' connects to 'nowhere'"):
        Circuit({"S": Node(OIL, 0.0, 1e-4)}, {"out": orifice}, rated_pressure=1e6,
                sources=TANK)
    with pytest.raises(CircuitError, match=r"node 'S' has volume 0 m³"):
        Circuit({"S": Node(OIL, 0.0)}, {"out": FixedOrifice(("S", "tank"), 1e-7)},
                rated_pressure=1e6, sources=TANK)
    with pytest.raises(CircuitError, match=r"node 'X' is connected to no element"):
        Circuit({"S": Node(OIL, 0.0, 1e-4), "X": Node(OIL, 0.0, 1e-4)},
                {"out": FixedOrifice(("S", "tank"), 1e-7)}, rated_pressure=1e6, sources=TANK)
    with pytest.raises(CircuitError, match=r"expected one node for each of its ports"):
        Circuit({"S": Node(OIL, 0.0, 1e-4)}, {"out": FixedOrifice(("S",), 1e-7)},
                rated_pressure=1e6, sources=TANK)
    cyl = DoubleActingCylinder.symmetric(1e-3, 4e-4, 0.2, 1.2e9)
    with pytest.raises(ValueError, match=r"bulk_modulus=None"):
        CylinderActuator(("A", "B"), cyl, MassSpringDamper(1.0))


def test_a_node_above_the_rated_pressure_stops_the_solve_with_a_status():
    c = Circuit({"S": Node(OIL, 0.0, 1e-5)},
                {"pump": _pump(1e-4), "out": FixedOrifice(("S", "tank"), 1e-9)},
                rated_pressure=1e6, sources=TANK)
    r = simulate(c, jnp.linspace(0.0, 1.0, 3), TIGHT)
    assert int(r.status) == Status.PRESSURE_OUT_OF_RANGE
    # the solve stops at the end of the step that crossed P_rated + 10 %
    assert float(r.final_state[0]) > 1.1e6 and float(r.t_final) < 1.0


def _loop_against_its_circuit(hand, ref, period, order, y_ranges, seed):
    """``as_circuit(hand)`` (the controller a ``SensedController`` of the circuit,
    reading its states by name) against ``hand`` (the controller reading the
    plant's state vector, the spool then held at its command): the right-hand
    side at random states (``order``: the circuit's names of ``hand``'s states,
    ``y_ranges`` their sampling ranges) and the tracking error over one period;
    returns the circuit, the permutation and both simulations."""
    from hydrajax.systems.circuit_plants import as_circuit

    circ = as_circuit(hand)
    perm = jnp.asarray([circ.state_index(n) for n in order])
    rng = np.random.default_rng(seed)
    for _ in range(3):
        y = jnp.asarray([rng.uniform(lo, hi) for lo, hi in y_ranges])
        t = float(rng.uniform(0.0, period))
        yc = jnp.zeros(len(order)).at[perm].set(y)
        np.testing.assert_allclose(circ.vector_field(t, yc)[perm], hand.vector_field(t, y),
                                   rtol=1e-13, atol=1e-12)
    ts = jnp.linspace(0.0, period, 101)
    settings = SolverSettings("tsit5", 1e-8, 1e-9, 200_000)
    a, b = simulate(hand, ts, settings), simulate(circ, ts, settings)
    assert int(a.status) == int(b.status) == 0
    err_hand = np.asarray(a.states[:, 0]) - np.asarray(jax.vmap(ref)(ts))
    np.testing.assert_allclose(b.outputs["valve.tracking_error"], err_hand, rtol=0,
                               atol=1e-6 * float(np.max(np.abs(err_hand))))
    return circ, perm, a, b


#: (x_p, ẋ_p, P_1, P_2) sampling ranges of the random states.
LOOP_STATES = ((-0.01, 0.01), (-0.05, 0.05), (3e6, 1e7), (3e6, 1e7))


def test_chapter5_loop_with_its_controller_in_the_circuit_tracks_as_the_plant_loop():
    """The singular-perturbation loop of Chapter 5 (its plant and nominal model
    from the study's module) with the controller reading the circuit's states:
    the same right-hand side at random states, and the same tracking error over
    one period of the sine reference."""
    from hydrajax.workflows.bulk_modulus_robustness import loop

    ref, period = loop.reference("sine")
    _loop_against_its_circuit(loop.system(ref), ref, period,
                              ("cylinder.x_p", "cylinder.v_p", "chamber_1", "chamber_2"),
                              LOOP_STATES, seed=1)


def test_pid_loop_with_its_controller_in_the_circuit_carries_its_integral_as_the_plant_loop():
    """The Chapter 5 PID loop (IntegralActionSystem around ValveCylinderSystem): the
    circuit carries z = ∫(x_d − x_p) dt as the state ``valve.z``; the same
    right-hand side at random states (z included) and the same tracking error
    over one period of the sine reference."""
    from hydrajax.workflows.bulk_modulus_robustness import loop

    ref, period = loop.reference("sine")
    hand = loop.system(ref, controller=loop.pid_controller(ref))
    order = ("cylinder.x_p", "cylinder.v_p", "chamber_1", "chamber_2", "valve.z")
    circ, perm, a, b = _loop_against_its_circuit(hand, ref, period, order,
                                                 LOOP_STATES + ((-1e-4, 1e-4),), seed=2)
    assert circ.state_names[-1] == "valve.z" and circ.state_units[-1] == "m s"
    np.testing.assert_allclose(circ.state_scale()[perm], hand.state_scale(), rtol=1e-15)
    np.testing.assert_allclose(b.states[:, perm[4]], a.states[:, 4], rtol=0,
                               atol=1e-6 * float(np.max(np.abs(a.states[:, 4]))))


def test_chapter5_marginal_bulk_modulus_of_the_loop_as_a_circuit():
    """Section 5.5's marginal β of the singular-perturbation loop, by bisection on the
    simulated stability verdict to 1e-6: the circuit form within 1e-4 relative of the
    loop closed around ``ValveCylinderSystem`` (the circuits issue's target), and both within 0.1 % of the
    Routh–Hurwitz boundary of the cancelled loop (docs/controller.md: the verdict's
    bias is 0.05 %)."""
    from hydrajax.systems.circuit_plants import as_circuit
    from hydrajax.systems.linear import routh_hurwitz_boundary
    from hydrajax.workflows.bulk_modulus_robustness import loop, tracking
    from hydrajax.workflows.bulk_modulus_robustness.study import GRIDS, SETTINGS

    ref, period = loop.reference("sine")
    hand = loop.system(ref, controller=loop.controller_for("singular_perturbation", ref))
    n, spp, window = GRIDS["sine"]
    NOMINAL_BULK_MODULUS, SPOOL_STROKE = loop.NOMINAL_BULK_MODULUS, loop.SPOOL_STROKE
    bracket = (0.085 * NOMINAL_BULK_MODULUS, 0.1 * NOMINAL_BULK_MODULUS)
    ratio = {}
    for name, system in (("hand", hand), ("circuit", as_circuit(hand))):
        run = tracking.make_runner(system, ref, period, n, spp, SETTINGS, SPOOL_STROKE,
                                   window_periods=window)
        beta, _, _ = tracking.bisect_marginal(run, *bracket, rtol=1e-6)
        ratio[name] = beta / NOMINAL_BULK_MODULUS
    assert ratio["circuit"] == pytest.approx(ratio["hand"], rel=1e-4)
    _, beta_star = routh_hurwitz_boundary(loop.MASS, loop.DAMPING, loop.STIFFNESS,
                                          *loop.gains(), loop.FORCE_GAIN)
    assert ratio["circuit"] == pytest.approx(float(beta_star) / NOMINAL_BULK_MODULUS, rel=1e-3)


def test_stribeck_friction_sets_the_steady_sliding_speed():
    """A load pushed by a constant force, both chambers vented through orifices
    K: steady sliding at v < 0 balances F against the chamber pressures
    (A|v|/K)² and the Stribeck friction (μ + ΔF_s e^{−(v/v_st)²}) + b|v|;
    v solved here by bisection."""
    area, k, force = 1e-3, 3e-6, 1500.0  # chamber B stays above the vapour floor
    mu, dfs, vst, b = 300.0, 400.0, 0.02, 2000.0
    cyl = DoubleActingCylinder.symmetric(area, 3e-3, 2.0, None, coulomb_friction=mu,
                                         viscous_friction=b, friction_velocity=1e-4,
                                         stribeck_friction=dfs, stribeck_velocity=vst)
    act = CylinderActuator(("A", "B"), cyl, MassSpringDamper(5.0), external_force=Constant(-force))
    c = Circuit({"A": Node(OIL, 0.0, 1e-5), "B": Node(OIL, 0.0, 1e-5)},
                {"load": act, "out_A": FixedOrifice(("A", "tank"), k),
                 "out_B": FixedOrifice(("B", "tank"), k)},
                rated_pressure=5e6, sources=TANK)
    r = _final(c, 0.3)
    v = float(r.final_state[c.state_index("load.v_p")])

    def balance(speed):  # speed = |v|; the friction opposes the motion
        p = (area * speed / k) ** 2
        return force - 2 * area * p - (mu + dfs * np.exp(-(speed / vst) ** 2)) - b * speed

    expected = brentq(balance, 1e-6, 1.0, xtol=1e-14)
    assert v == pytest.approx(-expected, rel=1e-5)


def test_directional_valve_carries_the_chapter4_servovalve():
    """The 4/3 element over the leaking servovalve (eqs. 4.4–4.5): at null the
    blocked ports sit at P_S/2 (eq. 4.6 with f = 1) and the supply draws the
    internal leakage of eq. (4.11) at x = 0, Q_S = 2K√(P_S − P_R)·x_0/√2, all of
    it returning to tank and none into the blocked ports."""
    from hydrajax.components import LeakyServovalve

    k, x0, ps = 3.4e-6, 5e-4, 20e6
    valve = DirectionalValve(("P", "T", "A", "B"), LeakyServovalve.symmetric(k, x0, 0.6),
                             Constant(0.0))
    q, _ = valve.rates(0.0, jnp.array([ps, 0.0, ps / 2, ps / 2]), jnp.zeros(0))
    leak = 2 * k * math.sqrt(ps) * x0 / math.sqrt(2)
    np.testing.assert_allclose(q, [-leak, leak, 0.0, 0.0], rtol=1e-12, atol=1e-18)
