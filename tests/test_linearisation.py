"""Linearisation by autodiff against the thesis's closed forms (3.9)–(3.10), an
equilibrium against the relief valve's static characteristic, and a frequency
response against simulated small-amplitude sines."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from hydrajax.components import (
    Constant,
    DoubleActingCylinder,
    MassSpringDamper,
    Sine,
    UnifiedProportionalValve,
)
from hydrajax.components.circuit import (
    CylinderActuator,
    DirectionalValve,
    FixedDisplacementPump,
    Fluid,
    HydraulicMotor,
    Node,
    PressureSource,
    ReliefValve,
)
from hydrajax.components.loads.rotary_inertia import RotaryInertia
from hydrajax.kernel.simulate import simulate
from hydrajax.kernel.solver import SolverSettings
from hydrajax.systems import Circuit
from hydrajax.workflows.linearisation import (
    OperatingPointError,
    equilibrium,
    linearise,
)

PS = 16e6
ALPHA, STROKE, LAP = 10e-6, 10e-3, 0.5e-3
AREA, VT, BETA, MASS, LEAK = 5.8e-4, 40e-6, 610e6, 20.0, 1.8e-11


def _chapter3_constant_volume():
    valve = UnifiedProportionalValve.symmetric(ALPHA, STROKE, LAP)
    cyl = DoubleActingCylinder.symmetric(AREA, VT, 0.05, None, LEAK, constant_volume=True)
    fluid = Fluid(BETA)
    return Circuit({"A": Node(fluid, PS / 2), "B": Node(fluid, PS / 2)},
                   {"valve": DirectionalValve(("supply", "tank", "A", "B"), valve, Constant(0.0)),
                    "cylinder": CylinderActuator(("A", "B"), cyl, MassSpringDamper(MASS))},
                   rated_pressure=PS,
                   sources={"supply": PressureSource(PS), "tank": PressureSource(0.0)})


def test_chapter3_plant_at_null_has_the_hydraulic_natural_frequency_and_damping():
    """About null (x_v = 0, P_1 = P_2 = P_S/2) the matched underlapped valve has
    K_q = 2α√(P_S/2) and K_c = αε/(2√(P_S/2)) (derivatives of eqs. 2.4–2.5), and
    the load mode of the constant-volume plant is eq. (3.9):
    ω_h = 2A√(β/(m V_t)), ζ_h = (R_ip + K_c)/A · √(β m/V_t); the velocity
    response to x_v is (K_q/A)·ω_h²/(s² + 2ζ_h ω_h s + ω_h²), eq. (3.10)."""
    c = _chapter3_constant_volume()
    lin = linearise(c, "elements.valve.command.value", "cylinder.v_p")
    r = math.sqrt(PS / 2)
    kq, kc = 2 * ALPHA * r, ALPHA * LAP / (2 * r)
    wh = 2 * AREA * math.sqrt(BETA / (MASS * VT))
    zh = (LEAK + kc) / AREA * math.sqrt(BETA * MASS / VT)
    pair = [m for m in lin.modes() if m["pole"].imag > 0]
    assert len(pair) == 1
    assert pair[0]["natural_frequency"] == pytest.approx(wh, rel=1e-9)
    assert pair[0]["damping_ratio"] == pytest.approx(zh, rel=1e-9)
    f = np.array([0.2, 1.0, 3.0]) * wh / (2 * math.pi)
    s = 2j * math.pi * f
    expected = kq / AREA * wh ** 2 / (s ** 2 + 2 * zh * wh * s + wh ** 2)
    np.testing.assert_allclose(lin.frequency_response(f), expected, rtol=1e-9)


def test_equilibrium_of_a_relieved_pump_is_its_static_characteristic():
    q, pc, g = 1e-4, 10e6, 1e-10
    c = Circuit({"S": Node(Fluid(1.5e9), 0.0, 1e-4)},
                {"pump": FixedDisplacementPump(("tank", "S"), q / 100, 100.0),
                 "relief": ReliefValve(("S", "tank"), pc, g)},
                rated_pressure=12e6, sources={"tank": PressureSource(0.0)})
    y = equilibrium(c, jnp.array([pc]))
    assert float(y[0]) == pytest.approx(pc + q / g, rel=1e-10)
    lin = linearise(c, "elements.pump.speed", "S", state=y)
    # δP' = (D δω − G δP)/C: one real pole at −G/C, the static gain D/G
    cap = 1e-4 / 1.5e9
    assert lin.poles[0].real == pytest.approx(-g / cap, rel=1e-10)
    assert lin.frequency_response([0.0])[0].real == pytest.approx((q / 100) / g, rel=1e-10)


def test_equilibrium_names_the_state_when_there_is_none():
    c = Circuit({"S": Node(Fluid(1.5e9), 0.0, 1e-4)},
                {"pump": FixedDisplacementPump(("tank", "S"), 1e-6, 100.0)},
                rated_pressure=12e6, sources={"tank": PressureSource(0.0)})
    with pytest.raises(OperatingPointError, match=r"no equilibrium found for the states \['S'\]"):
        equilibrium(c)


def _valve_motor(command):
    valve = UnifiedProportionalValve.symmetric(2e-6, 2e-3, 0.2e-3)
    fluid = Fluid(1.4e9)
    motor = HydraulicMotor(("A", "B"), 1.6e-6, RotaryInertia(2e-3, 0.02), 1e-12)
    return Circuit({"A": Node(fluid, PS / 2, 0.3e-3), "B": Node(fluid, PS / 2, 0.3e-3)},
                   {"valve": DirectionalValve(("supply", "tank", "A", "B"), valve, command),
                    "motor": motor},
                   rated_pressure=PS,
                   sources={"supply": PressureSource(PS), "tank": PressureSource(0.0)})


def test_motor_frequency_response_matches_simulated_small_sines():
    """A proportional valve driving a motor: the amplitude and phase of the
    speed under a 20 µm sine command (1 % of the spool stroke), fitted over
    whole periods after the transient, against |H| and arg H of the
    linearisation at three frequencies (below, near and above the hydraulic
    resonance)."""
    lin = linearise(_valve_motor(Constant(0.0)), "elements.valve.command.value",
                    "motor.omega")
    pair = [m for m in lin.modes() if m["pole"].imag > 0][0]
    f_res = pair["natural_frequency"] / (2 * math.pi)
    amplitude = 20e-6
    settings = SolverSettings("tsit5", 1e-9, 1e-11, 400_000)
    for f in (0.3 * f_res, f_res, 3.0 * f_res):
        c = _valve_motor(Sine(amplitude, f))
        settle = 12.0 / (pair["damping_ratio"] * pair["natural_frequency"])
        periods = math.ceil(settle * f) + 4
        ts = (periods - 4 + np.arange(4 * 64) / 64) / f
        r = simulate(c, jnp.asarray(np.concatenate([[0.0], ts])), settings)
        assert int(r.status) == 0
        w = np.asarray(r.outputs["motor.omega"])[1:]
        basis = np.stack([np.sin(2 * np.pi * f * ts), np.cos(2 * np.pi * f * ts),
                          np.ones_like(ts), ts - ts.mean()], axis=1)
        coef = np.linalg.lstsq(basis, w, rcond=None)[0]
        simulated = (coef[0] + 1j * coef[1]) / amplitude  # sin → 1, cos → j
        h = lin.frequency_response([f])[0]
        assert abs(simulated) == pytest.approx(abs(h), rel=5e-3), f
        assert np.angle(simulated / h) == pytest.approx(0.0, abs=5e-3), f


def test_frequency_response_sweep_metric_is_eq_3_10_for_every_mass(tmp_path):
    """A sweep over the load mass with a ``frequency_response`` metric (the
    velocity response to the spool command of the Chapter 3 plant at null, as
    an inline circuit): every scenario's magnitudes are |(K_q/A) ω_h²/(s² +
    2ζ_h ω_h s + ω_h²)| of eq. (3.10) with that mass, and the Bode figure (a
    metrics figure over the frequency dimension) is written."""
    import textwrap

    import xarray as xr

    from hydrajax.faces.cli import main

    freqs = [10.0, 50.0, 100.0, 150.0, 200.0, 300.0]
    cfg = tmp_path / "bode.toml"
    cfg.write_text(textwrap.dedent(f"""
        [parameters]
        [models.plant]
        builder = "circuit"
        [models.plant.circuit]
        rated_pressure = {PS}
        period = 0.1
        [models.plant.circuit.fluid]
        bulk_modulus = {BETA}
        [models.plant.circuit.sources]
        supply = {PS}
        tank = 0.0
        [models.plant.circuit.nodes.A]
        initial_pressure = {PS / 2}
        [models.plant.circuit.nodes.B]
        initial_pressure = {PS / 2}
        [models.plant.circuit.elements.valve]
        kind = "directional_valve"
        P = "supply"
        T = "tank"
        A = "A"
        B = "B"
        flow_coefficient = {ALPHA}
        spool_stroke = {STROKE}
        lap_PA = {LAP}
        lap_PB = {LAP}
        lap_AT = {LAP}
        lap_BT = {LAP}
        command = {{ kind = "constant", value = 0.0 }}
        [models.plant.circuit.elements.cylinder]
        kind = "cylinder"
        A = "A"
        B = "B"
        area_A = {AREA}
        area_B = {AREA}
        volume_A = {VT / 2}
        volume_B = {VT / 2}
        stroke = 0.01
        leakage_coefficient = {LEAK}
        mass = {MASS}
        [solver]
        name = "tsit5"
        rtol = 1e-6
        atol = 1e-8
        max_steps = 10000
        [time]
        periods = 2
        points_per_period = 16
        metric_periods = 1
        [[axes]]
        name = "mass"
        path = "elements.cylinder.mass"
        values = [10.0, 20.0, 40.0]
        [metrics.gain]
        kind = "frequency_response"
        model = "plant"
        input = "elements.valve.command"
        input_unit = "m"
        output = "cylinder.v_p"
        frequencies = {freqs}
        [[outputs.figures]]
        kind = "metrics"
        file = "bode"
        metrics = ["gain"]
        x = "gain_frequency"
        lines = "mass"
        logx = true
        logy = true
    """))
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    ds = xr.open_zarr(out / "results.zarr")
    assert ds["gain"].dims == ("mass", "gain_frequency")
    assert ds["gain"].attrs["units"] == "(m/s)/(m)"
    r = math.sqrt(PS / 2)
    kq, kc = 2 * ALPHA * r, ALPHA * LAP / (2 * r)
    s = 2j * np.pi * np.asarray(freqs)
    for i, m in enumerate((10.0, 20.0, 40.0)):
        wh = 2 * AREA * math.sqrt(BETA / (m * VT))
        zh = (LEAK + kc) / AREA * math.sqrt(BETA * m / VT)
        expected = np.abs(kq / AREA * wh ** 2 / (s ** 2 + 2 * zh * wh * s + wh ** 2))
        np.testing.assert_allclose(ds["gain"].values[i], expected, rtol=1e-9)
    assert (out / "figures" / "bode.png").is_file()


def test_linearise_command_names_a_bad_path(capsys):
    from hydrajax.faces.cli import main

    code = main(["linearise", "sweeps/circuits/motor_drive.toml", "--input",
                 "elements.valve.comand", "--output", "motor.omega"])
    assert code == 2
    err = capsys.readouterr().err
    assert "path 'elements.valve.comand': at elements.valve: DirectionalValve has no 'comand'" in err
    assert "command" in err
