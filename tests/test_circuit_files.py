"""Circuit files: the [circuit] table read, validated and built; a sweep over one."""

import json
import textwrap
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax.faces.config.circuit import read_circuit, read_circuit_file
from hydrajax.faces.cli import main
from hydrajax.faces.config.loader import load_config
from hydrajax.io.schema import ConfigError
from hydrajax.systems import Circuit

SHIPPED = "sweeps/circuits/supply_side.toml"


def _table(**changes):
    base = {
        "rated_pressure": "10 MPa",
        "fluid": {"bulk_modulus": "1.5 GPa"},
        "sources": {"tank": 0.0},
        "nodes": {"S": {"volume": "0.1 L", "initial_pressure": "1 bar"}},
        "elements": {
            "pump": {"kind": "fixed_pump", "inlet": "tank", "outlet": "S",
                     "displacement": "10 cm^3/revolution", "speed": "1500 rpm"},
            "relief": {"kind": "relief_valve", "inlet": "S", "outlet": "tank",
                       "cracking_pressure": "8 MPa", "flow_gradient": "2 L/min/bar"},
        },
    }
    for path, value in changes.items():
        keys = path.split("__")
        t = base
        for k in keys[:-1]:
            t = t[k]
        if value is None:
            del t[keys[-1]]
        else:
            t[keys[-1]] = value
    return base


def test_units_are_converted_and_the_relief_pressure_is_the_closed_form():
    netlist, _ = read_circuit(_table(), "rig.toml")
    circuit = netlist.build()
    assert isinstance(circuit, Circuit)
    pump = circuit.elements["pump"]
    assert float(pump.displacement) == pytest.approx(10e-6 / (2 * np.pi), rel=1e-12)
    assert float(pump.speed) == pytest.approx(1500 * 2 * np.pi / 60, rel=1e-12)
    g = float(circuit.elements["relief"].flow_gradient)
    assert g == pytest.approx(2e-3 / 60 / 1e5, rel=1e-12)
    # the path table addresses every value; a changed value rebuilds the circuit
    table = netlist.parameters()
    assert table["elements.relief.cracking_pressure"][:2] == ("Pa", 8e6)
    rebuilt = netlist.build({"elements.relief.cracking_pressure": 9e6})
    assert float(rebuilt.elements["relief"].cracking_pressure) == 9e6


@pytest.mark.parametrize("changes, message", [
    ({"elements__relief__outlet": None},
     "rig.toml: circuit.elements.relief.outlet: port 'outlet' of this relief_valve is not "
     "connected"),
    ({"elements__relief__outlet": "drain"},
     "rig.toml: circuit.elements.relief.outlet: expected the name of a node or source "
     "(S, tank) (got 'drain')"),
    ({"nodes__S__volume": None},
     "rig.toml: circuit: node 'S' has volume 0 m³"),
    ({"elements__relief__cracking_pressure": "8 m"},
     "rig.toml: circuit.elements.relief.cracking_pressure: expected a quantity convertible "
     "to Pa (got '8 m'"),
    ({"elements__pump__kind": "turbine"},
     "rig.toml: circuit.elements.pump.kind: expected one of: accumulator"),
    ({"elements__relief__crack": "8 MPa"},
     "rig.toml: circuit.elements.relief.crack: unknown parameter; expected one of:"),
    ({"elements__relief__cracking_pressure": "-1 MPa"},
     "rig.toml: circuit.elements.relief: ReliefValve(cracking_pressure=-1e+06): "
     "cracking_pressure [Pa] must be > 0"),
    ({"rated_pressure": None}, "rig.toml: circuit.rated_pressure: required"),
])
def test_each_structure_or_value_problem_is_one_line_naming_the_key(changes, message):
    with pytest.raises(ConfigError) as err:
        read_circuit(_table(**changes), "rig.toml")
    assert message in str(err.value)


def test_an_actuator_without_a_load_is_named():
    table = _table()
    table["nodes"] |= {"A": {"initial_pressure": 0.0}, "B": {"initial_pressure": 0.0}}
    table["elements"]["cyl"] = {"kind": "cylinder", "A": "A", "B": "B", "area_A": "5 cm^2",
                                "area_B": "5 cm^2", "volume_A": "0.1 L", "volume_B": "0.1 L",
                                "stroke": "0.1 m"}
    with pytest.raises(ConfigError, match=r"circuit.elements.cyl.mass: required parameter "
                                          r"missing \(m, piston plus load \[kg\]\)"):
        read_circuit(table, "rig.toml")


def test_all_problems_are_reported_together():
    with pytest.raises(ConfigError) as err:
        read_circuit(_table(elements__relief__outlet=None,
                            elements__pump__speed="1500 m"), "rig.toml")
    assert len(str(err.value).splitlines()) == 2


def test_shipped_circuit_reads_and_its_valve_is_the_chapter3_land_model():
    netlist, extra = read_circuit_file(SHIPPED)
    assert extra == {"excitation": "valve"}
    c = netlist.build()
    p = jnp.array([16e6, 0.0, 8e6, 8e6])
    q = c.elements["valve"].rates(0.05, p, jnp.zeros(0))[0]
    # at t = T/4 the spool is at +A_v = 8 mm: P→A open 8 mm, B→T open 8 mm (eq. 2.4–2.5)
    alpha, dp = 10e-6, 8e6
    assert float(q[2]) == pytest.approx(alpha * 8e-3 * np.sqrt(dp), rel=1e-9)
    assert float(q[3]) == pytest.approx(-alpha * 8e-3 * np.sqrt(dp), rel=1e-9)


def test_a_constant_volume_cylinder_keeps_its_chamber_volumes(tmp_path):
    """``constant_volume`` (eq. 3.6) freezes V_i at V_i0; by default V_1 = V_10 + A_1 x_p
    and V_2 = V_20 − A_2 x_p (eq. 2.6). It is an on/off option of the file, and a sweep
    parameter by path, fixed for the whole sweep."""
    text = Path("sweeps/circuits/ch3_plant.toml").read_text()
    netlist, _ = read_circuit_file("sweeps/circuits/ch3_plant.toml")
    assert netlist.switches()["elements.cylinder.constant_volume"][0] is False
    v0, a, x = 20e-6, 5.8e-4, 0.01
    for frozen, expected in ((False, (v0 + a * x, v0 - a * x)), (True, (v0, v0))):
        c = netlist.build({"elements.cylinder.constant_volume": frozen})
        y = c.initial_state().at[c.state_index("cylinder.x_p")].set(x)
        np.testing.assert_allclose(np.asarray(c.node_volumes(y)), expected, rtol=1e-12)
        assert bool(c.out_of_stroke(y.at[c.state_index("cylinder.x_p")].set(0.03))) != frozen
    path = tmp_path / "plant.toml"
    path.write_text(text.replace('kind = "cylinder"', 'kind = "cylinder"\nconstant_volume = 1'))
    with pytest.raises(ConfigError) as err:
        read_circuit_file(path)
    assert (f"{path}: circuit.elements.cylinder.constant_volume: expected true or false "
            "(got 1)") in str(err.value)
    path.write_text(text.replace('kind = "cylinder"', 'kind = "cylinder"\nconstant_volume = true'))
    frozen, _ = read_circuit_file(path)
    assert frozen.build().elements["cylinder"].cylinder.constant_volume


def test_circuit_sweep_runs_from_the_command_line(tmp_path):
    """The shipped supply-side sweep, smoke-sized: every scenario succeeds, and
    the minimum supply pressure lies below the relief valve's cracking pressure
    plus its full-flow override (12 L/min at 2 L/min/bar: 6 bar) and above the
    accumulator's lowest precharge."""
    out = tmp_path / "run"
    assert main(["run", "sweeps/supply_side.toml", "--smoke", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"]["per_model"]["rig"] == {"success": summary["n_scenarios"]}
    low = summary["headline"]["supply_min"]
    assert 6e6 < low["min"] and low["max"] < 16e6 + 6e5


def test_a_sweep_names_an_unknown_circuit_parameter(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(textwrap.dedent(f"""
        [parameters]
        [models.rig]
        builder = "circuit"
        circuit = "{Path(SHIPPED).resolve()}"
        [solver]
        name = "tsit5"
        rtol = 1e-6
        atol = 1e-8
        max_steps = 1000
        [time]
        periods = 2
        points_per_period = 16
        metric_periods = 1
        [[axes]]
        name = "x"
        path = "elements.relief.cracking"
        values = [1.0, 2.0]
    """))
    with pytest.raises(ConfigError, match=r"axes\[0\].path: unknown parameter "
                                          r"'elements.relief.cracking'; expected one of: .*"
                                          r"elements.relief.cracking_pressure"):
        load_config(cfg)


def test_shipped_motor_drive_settles_at_the_speed_of_its_flow_and_torque_balance():
    """sweeps/circuits/motor_drive.toml after the step (x = 2 mm, supply lands
    open x + ε): the valve's P→A and B→T flows and the motor's D ω + C_l Δp are
    one flow, so P_A = P_S − P_B, and D (P_A − P_B) = b ω + T_c tanh(ω/ω_s);
    ω solved here by bisection on those three equations."""
    from scipy.optimize import brentq

    from hydrajax.kernel.simulate import simulate
    from hydrajax.kernel.solver import SolverSettings

    netlist, _ = read_circuit_file("sweeps/circuits/motor_drive.toml")
    c = netlist.build()
    r = simulate(c, jnp.linspace(0.0, 4.0, 3), SolverSettings("tsit5", 1e-9, 1e-11, 400_000))
    assert int(r.status) == 0
    ps, alpha, opening = 16e6, 4e-6, 2e-3 + 0.05e-3
    d, b, tc, ws, cl = 10e-6 / (2 * np.pi), 0.02, 1.0, 0.5, 2e-13

    def residual(w):
        dp = (b * w + tc * np.tanh(w / ws)) / d
        pb = (ps - dp) / 2
        return alpha * opening * np.sqrt(pb) - d * w - cl * dp

    expected = brentq(residual, 1.0, 100.0, xtol=1e-12)
    assert float(r.final_state[c.state_index("motor.omega")]) == pytest.approx(expected, rel=1e-6)


def test_shipped_counterbalance_circuit_holds_the_load_until_the_valve_moves():
    """Before the spool moves (t < 0.5 s) the load hangs on the counterbalance
    valve: the piston stays and the cap pressure is m g/A_cap."""
    from hydrajax.kernel.simulate import simulate
    from hydrajax.kernel.solver import SolverSettings

    netlist, _ = read_circuit_file("sweeps/circuits/counterbalance.toml")
    c = netlist.build()
    r = simulate(c, jnp.linspace(0.0, 0.45, 2), SolverSettings("tsit5", 1e-9, 1e-11, 400_000))
    assert int(r.status) == 0
    assert float(r.final_state[c.state_index("cylinder.x_p")]) == pytest.approx(0.2, abs=1e-7)
    assert float(r.final_state[c.state_index("cap")]) == pytest.approx(2000 * 9.81 / 3.117e-3,
                                                                       rel=1e-4)


def test_shipped_servo_loop_circuit_carries_the_chapter5_controller():
    """sweeps/circuits/supply_servo_loop.toml: the singular-perturbation
    controller built from the circuit's cylinder and valve is the Chapter 5
    study's (Section 5.5: the nominal plant without β, k_p = ω_n², k_v = 2ζω_n,
    K, the command limit and the reference), reading the cylinder's states."""
    from hydrajax.workflows.bulk_modulus_robustness import loop

    netlist, _ = read_circuit_file("sweeps/circuits/supply_servo_loop.toml")
    sensed = netlist.build().controllers["valve"]
    assert sensed.sensors == ("cylinder.x_p", "cylinder.v_p", "A", "B")
    ours, theirs = sensed.controller, loop.singular_perturbation_controller(loop.sine_reference())
    for field in ("areas", "volumes", "leakage_coefficient", "flow_coefficient",
                  "supply_pressure", "return_pressure", "mass", "damping", "stiffness"):
        np.testing.assert_allclose(getattr(ours.nominal, field), getattr(theirs.nominal, field),
                                   rtol=1e-12, err_msg=field)
    for field in ("position_gain", "velocity_gain", "force_gain", "command_limit"):
        assert float(getattr(ours, field)) == pytest.approx(float(getattr(theirs, field)),
                                                            rel=1e-5), field
    t = jnp.linspace(0.0, 0.1, 7)
    np.testing.assert_allclose([float(ours.reference(x)) for x in t],
                               [float(theirs.reference(x)) for x in t], rtol=1e-12, atol=1e-15)


def test_a_pid_controller_in_a_circuit_file_has_its_gains_and_its_integral_state(tmp_path):
    """``kind = "pid"`` on the servo loop's valve: the gains are the Chapter 5
    study's PID (:func:`loop.pid_gains`, given here in the file's units) and
    the circuit carries the error integral as the state ``valve.z`` [m s]; an
    unknown gain is named with the keys the kind takes."""
    from hydrajax.workflows.bulk_modulus_robustness import loop

    kp, ki, kd, ff = (float(g) for g in loop.pid_gains())
    text = Path("sweeps/circuits/supply_servo_loop.toml").read_text()
    start = text.index('kind = "singular_perturbation"')
    end = text.index("reference = ", start)
    pid = (f'kind = "pid"\nactuator = "cylinder"\nproportional_gain = {kp!r}\n'
           f'integral_gain = "{ki!r} 1/s"\nderivative_gain = "{kd * 1e3!r} ms"\n'
           f'feedforward_gain = "{ff!r} s"\ncommand_limit = "2 mm"\n')
    path = tmp_path / "pid_loop.toml"
    path.write_text(text[:start] + pid + text[end:])
    netlist, _ = read_circuit_file(path)
    circuit = netlist.build()
    assert circuit.state_names[-1] == "valve.z" and circuit.state_units[-1] == "m s"
    ctrl = circuit.controllers["valve"].controller
    for field, value in (("proportional_gain", kp), ("integral_gain", ki),
                         ("derivative_gain", kd), ("feedforward_gain", ff),
                         ("command_limit", 2e-3)):
        assert float(getattr(ctrl, field)) == pytest.approx(value, rel=1e-12), field
    assert "controllers.valve.integral_gain" in netlist.parameters()
    path.write_text(text[:start] + pid.replace("proportional_gain", "position_gain")
                    + text[end:])
    with pytest.raises(ConfigError) as err:
        read_circuit_file(path)
    assert str(err.value).splitlines() == [
        f"{path}: circuit.controllers.valve.position_gain: unknown parameter; expected one "
        "of: actuator, command_limit, derivative_gain, feedforward_gain, integral_gain, kind, "
        "proportional_gain, reference",
        f"{path}: circuit.controllers.valve.proportional_gain: required parameter missing "
        "(K_P [1])"]


def test_a_feedback_linearising_controller_in_a_circuit_file_is_the_studys(tmp_path):
    """``kind = "feedback_linearising"`` on the servo loop's valve, with the Chapter 5
    study's ω_n, ζ, λ = β_nom K and β_nom: the gains and the nominal plant are those
    of the study's baseline (:func:`loop.feedback_linearising_controller`)."""
    from hydrajax.workflows.bulk_modulus_robustness import loop

    text = Path("sweeps/circuits/supply_servo_loop.toml").read_text()
    lam = loop.NOMINAL_BULK_MODULUS * loop.FORCE_GAIN
    fl = text.replace('kind = "singular_perturbation"', 'kind = "feedback_linearising"').replace(
        'force_gain = "1e-6 m^2/(N s)"',
        f'force_rate = "{lam!r} 1/s"\nnominal_bulk_modulus = "{loop.NOMINAL_BULK_MODULUS!r} Pa"')
    path = tmp_path / "fl_loop.toml"
    path.write_text(fl)
    netlist, _ = read_circuit_file(path)
    ours = netlist.build().controllers["valve"].controller
    theirs = loop.feedback_linearising_controller(loop.sine_reference())
    assert type(ours) is type(theirs)
    for field in ("areas", "volumes", "flow_coefficient", "supply_pressure", "mass", "damping",
                  "stiffness"):
        np.testing.assert_allclose(getattr(ours.nominal, field), getattr(theirs.nominal, field),
                                   rtol=1e-12, err_msg=field)
    for field in ("position_gain", "velocity_gain", "force_rate", "nominal_bulk_modulus",
                  "command_limit"):
        assert float(getattr(ours, field)) == pytest.approx(float(getattr(theirs, field)),
                                                            rel=1e-5), field


def test_a_sweep_names_the_node_that_left_its_range(tmp_path):
    """A pump into a node drained by an orifice K: the node settles at
    (Q/K)², below the rated pressure at the low speed and above it (by more
    than the 10 % margin) at the high one. The high-speed scenario stops with
    pressure_out_of_range and the summary names the node; the other succeeds."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(textwrap.dedent("""
        [parameters]
        [models.rig]
        builder = "circuit"
        [models.rig.circuit]
        rated_pressure = "10 MPa"
        period = "0.5 s"
        [models.rig.circuit.fluid]
        bulk_modulus = "1.5 GPa"
        [models.rig.circuit.sources]
        tank = 0.0
        [models.rig.circuit.nodes.S]
        volume = "0.1 L"
        initial_pressure = 0.0
        [models.rig.circuit.elements.pump]
        kind = "fixed_pump"
        inlet = "tank"
        outlet = "S"
        displacement = "1e-6 m^3/rad"
        speed = 100.0
        [models.rig.circuit.elements.out]
        kind = "orifice"
        a = "S"
        b = "tank"
        flow_coefficient = "4e-8 m^3/(s Pa^0.5)"
        [solver]
        name = "tsit5"
        rtol = 1e-6
        atol = 1e-8
        max_steps = 100000
        [time]
        periods = 2
        points_per_period = 16
        metric_periods = 1
        [[axes]]
        name = "speed"
        path = "elements.pump.speed"
        values = [100.0, 150.0]
        [metrics.p_max]
        kind = "maximum"
        output = "S.P"
        model = "rig"
    """))
    # (Q/K)² = 6.25 MPa at 100 rad/s, 14.1 MPa at 150 rad/s (> 11 MPa)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"]["per_model"]["rig"] == {"success": 1, "pressure_out_of_range": 1}
    assert summary["status"]["limits"] == {"rig": {"S: above rated pressure": 1}}
    import xarray as xr
    ds = xr.open_zarr(out / "results.zarr")
    assert float(ds["p_max"].values[0]) == pytest.approx((100e-6 / 4e-8) ** 2, rel=1e-4)
    assert np.isnan(ds["p_max"].values[1])


def test_sensitivities_of_a_circuit_metric_match_central_differences(tmp_path):
    """[[sensitivities]] on circuit parameters by path (forward mode through
    the solve) against central differences of the same compiled scenario
    function: the rms motor speed of sweeps/circuits/motor_drive.toml."""
    from hydrajax.workflows.sweep import compile_plan, plan_sweep
    from hydrajax.workflows.sweep.scenario import sensitivity_names

    paths = ("elements.motor.inertia", "elements.valve.flow_coefficient")
    cfg = tmp_path / "s.toml"
    cfg.write_text(textwrap.dedent(f"""
        [parameters]
        [models.drive]
        builder = "circuit"
        circuit = "{Path('sweeps/circuits/motor_drive.toml').resolve()}"
        [solver]
        name = "tsit5"
        rtol = 1e-12
        atol = 1e-14
        max_steps = 200000
        [time]
        periods = 2
        points_per_period = 64
        metric_periods = 1
        [metrics.speed]
        kind = "rms"
        output = "motor.omega"
        model = "drive"
        [[sensitivities]]
        metric = "speed"
        parameters = {list(paths)}
    """))
    spec = load_config(cfg).spec
    # five rows fed to the compiled call directly: one device, whatever an earlier
    # in-process command set the host device count to
    compiled = compile_plan(plan_sweep(spec, chunk_size=5, devices=1))
    h = 1e-4
    p0 = np.array([spec.parameters[p] for p in paths])
    rows = [p0.copy()]
    for j in range(len(paths)):
        for sign in (+1, -1):
            r = p0.copy()
            r[j] *= 1 + sign * h
            rows.append(r)
    out = {k: np.asarray(v) for k, v in
           compiled.call({p: np.array([r[j] for r in rows]) for j, p in enumerate(paths)}).items()}
    assert np.all(out["status_drive"] == 0)
    m = out["speed"]
    for j, p in enumerate(paths):
        raw, _ = sensitivity_names("speed", p)
        fd = (m[1 + 2 * j] - m[2 + 2 * j]) / (2 * h * p0[j])
        assert out[raw][0] == pytest.approx(fd, rel=1e-5), p
        assert abs(out[raw][0] * p0[j] / m[0]) > 1e-2  # a real dependence
