"""A circuit file as the rig of ``hydrajax diagnose`` and ``hydrajax design``.

The circuit below is the README's diagnosis rig drawn as a circuit, with the
chamber volumes split between the cylinder and its port nodes and the damping
between the cylinder's viscous friction and the load. Read as a rig it must
give the rig file's numbers (the sums), and the diagnosis plant built from it
must have the right-hand side of the circuit itself (two implementations: the
circuit layer and the hand-written plant).
"""

import dataclasses
import json

import jax.numpy as jnp
import numpy as np
import pytest
from hidden_effects import RIG_TOML as NOMINAL_RIG_TOML

from hydrajax.components.inputs.sine import Sine
from hydrajax.faces.cli import main
from hydrajax.faces.config.circuit import read_circuit_file
from hydrajax.faces.config.rig import read_rig_source
from hydrajax.workflows.diagnosis import (
    diagnose_record_file,
    generate,
    read_rig,
    write_time_series,
)
from hydrajax.workflows.diagnosis.data import read_rig_file

#: The README's diagnosis rig (tests/hidden_effects.py) with a rated current and a
#: leakage-gain start, so that the [diagnosis] table is read too.
RIG_TOML = (NOMINAL_RIG_TOML.replace("L = 1e-3", 'L = 1e-3\nrated_current = "10 mA"')
            + "[options]\nleakage_gain = 0.5\n")

CIRCUIT_TOML = """\
[circuit]
rated_pressure = "20 MPa"

[circuit.fluid]
bulk_modulus = "1 GPa"

[circuit.sources]
supply = "100 bar"
tank = "0 Pa"

[circuit.nodes.A]
volume = "0.02 L"
initial_pressure = "5 MPa"
[circuit.nodes.B]
volume = "0.02 L"
initial_pressure = "5 MPa"

[circuit.elements.valve]
kind = "directional_valve"
P = "supply"
T = "tank"
A = "A"
B = "B"
flow_coefficient = "2e-5 m^2.5/kg^0.5"
spool_stroke = "1 mm"
command = { kind = "sine", amplitude = "0.6 mm", frequency = "4 Hz" }

[circuit.elements.cylinder]
kind = "cylinder"
A = "A"
B = "B"
area_A = "5 cm^2"
area_B = "5 cm^2"
volume_A = "0.05 L"
volume_B = "0.05 L"
stroke = "0.2 m"
viscous_friction = "500 N s/m"
mass = "20 kg"
damping = "1500 N s/m"

[diagnosis]
rated_current = "10 mA"
[diagnosis.options]
leakage_gain = 0.5
[diagnosis.noise]
Q = "0.1 L/min"
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "rig.toml").write_text(RIG_TOML)
    (tmp_path / "circuit.toml").write_text(CIRCUIT_TOML)
    return tmp_path / "rig.toml", tmp_path / "circuit.toml"


def test_the_circuit_read_as_a_rig_is_the_rig_file(files):
    rig_path, circuit_path = files
    rig_file, replaced = read_rig_source(circuit_path)
    got, want = dataclasses.asdict(rig_file.rig()), dataclasses.asdict(read_rig(rig_path))
    assert got.keys() == want.keys()
    for k, v in want.items():
        assert got[k] == (pytest.approx(v, rel=1e-14) if isinstance(v, float) else v), k
    assert replaced == ["elements.valve.command", "nodes.A.initial_pressure",
                        "nodes.B.initial_pressure"]
    # [diagnosis.noise] is the rig file's [noise]: the flow meter's, the rest default
    noise, default = rig_file.noise.sigma(), read_rig_file(rig_path).noise.sigma()
    assert noise["Q"] == pytest.approx(0.1e-3 / 60, rel=1e-12)
    assert {k: v for k, v in noise.items() if k != "Q"} == {k: v for k, v in default.items()
                                                           if k != "Q"}
    # a rig file reads as before
    plain, replaced = read_rig_source(rig_path)
    assert plain.rig() == read_rig(rig_path) and replaced == []


def test_the_diagnosis_plant_of_the_circuit_has_the_circuits_right_hand_side(files):
    _, circuit_path = files
    netlist, _ = read_circuit_file(circuit_path)
    circuit = netlist.build()
    rig = read_rig_source(circuit_path)[0].rig()
    plant = rig.plant(Sine(6e-4, 4.0, 0.0, 0.0))
    order = [circuit.state_index(n) for n in ("cylinder.x_p", "cylinder.v_p", "A", "B")]
    rng = np.random.default_rng(0)
    for _ in range(8):
        x, v = rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1)
        p1, p2 = rng.uniform(1e6, 9e6, 2)
        t = float(rng.uniform(0.0, 0.25))
        yc = jnp.zeros(len(circuit.state_names)).at[jnp.asarray(order)].set(
            jnp.asarray([x, v, p1, p2]))
        yp = jnp.asarray([x, v, p1, p2, 6e-4 * np.sin(2 * np.pi * 4.0 * t)])
        np.testing.assert_allclose(np.asarray(circuit.vector_field(t, yc))[order],
                                   np.asarray(plant.vector_field(t, yp))[:4],
                                   rtol=1e-12, atol=1e-9)


BAD = [
    ('[circuit.elements.valve]\nkind = "directional_valve"',
     '[circuit.elements.relief]\nkind = "relief_valve"\ninlet = "A"\noutlet = "tank"\n'
     'cracking_pressure = "9 MPa"\nflow_gradient = "1e-10 m^3/(s Pa)"\n\n'
     '[circuit.elements.valve]\nkind = "directional_valve"',
     "circuit.elements.relief: a relief_valve is not part of a diagnosis rig"),
    ('spool_stroke = "1 mm"', 'spool_stroke = "1 mm"\nlap_PA = "0.02 mm"',
     "circuit.elements.valve.lap_PA: expected 0 in the baseline: the diagnosis finds it "
     "(effect valve_lap) (got 2e-05)"),
    ('area_B = "5 cm^2"', 'area_B = "5 cm^2"\nleakage_coefficient = "1e-12 m^3/(s Pa)"',
     "circuit.elements.cylinder.leakage_coefficient: expected 0 in the baseline: the "
     "diagnosis finds it (effect cylinder_leakage)"),
    ('bulk_modulus = "1 GPa"', 'bulk_modulus = "1 GPa"\nair_content = 0.01',
     "circuit.fluid.air_content: expected 0 in the baseline"),
    ('kind = "cylinder"\nA = "A"\nB = "B"', 'kind = "cylinder"\nA = "B"\nB = "A"',
     "circuit.elements.cylinder.A: expected node 'A', the valve's A port"),
    ('A = "A"\nB = "B"\nflow_coefficient', 'A = "tank"\nB = "B"\nflow_coefficient',
     "circuit.elements.valve.A: expected a node (a chamber of the cylinder); got source "
     "'tank'"),
    ('T = "tank"', 'T = "B"',
     "circuit.elements.valve.T: expected a source (an ideal pressure)"),
    ('mass = "20 kg"', 'mass = "20 kg"\nforce = "-196 N"',
     "circuit.elements.cylinder.force: expected 0"),
    ("leakage_gain = 0.5", "leakage_gain = -1",
     "diagnosis.options.leakage_gain: expected >= 0 1 (got -1)"),
    ("[diagnosis]", "[extra]\nx = 1\n[diagnosis]",
     "extra: unknown key in a circuit file read as a rig; expected one of: circuit, diagnosis"),
]


@pytest.mark.parametrize("old,new,message", BAD, ids=[b[2].split(":")[0] for b in BAD])
def test_a_circuit_that_is_not_a_diagnosis_rig_is_refused_by_key(tmp_path, capsys, old, new,
                                                                 message):
    assert old in CIRCUIT_TOML
    path = tmp_path / "circuit.toml"
    path.write_text(CIRCUIT_TOML.replace(old, new, 1))
    (tmp_path / "data.csv").write_text("t,xv,xp\n0,0,0\n")
    assert main(["diagnose", str(tmp_path / "data.csv"), "--rig", str(path),
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {message}" in err, err


def test_the_record_is_checked_against_the_circuits_stroke(files, tmp_path):
    # the record's range checks use the rig the circuit was read as (S = 0.2 m)
    _, circuit_path = files
    rig_file, _ = read_rig_source(circuit_path)
    rows = "\n".join(f"{k * 1e-3},0,{0.13 if k == 60 else 0.0}" for k in range(100))
    (tmp_path / "data.csv").write_text("t,xv,xp\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"line 62, column 'xp': 0.13 m is outside what the "
                                         r"rig can produce, expected \|xp\| <= S/2 \+ 0.05 S = "
                                         r"0.11 m \(stroke S = 0.2 m\)"):
        diagnose_record_file(tmp_path / "data.csv", rig_file)


def test_design_takes_the_circuit_file(tmp_path, capsys):
    path = tmp_path / "circuit.toml"
    path.write_text(CIRCUIT_TOML.replace('mass = "20 kg"', 'mass = "20 kg"\nforce = "-196 N"'))
    assert main(["design", "--rig", str(path), "--effects", "coulomb_friction", "--duration",
                 "0.4 s", "--rate", "250 Hz", "--out", str(tmp_path / "out")]) == 2
    assert f"{path}: circuit.elements.cylinder.force: expected 0" in capsys.readouterr().err


@pytest.mark.expensive
def test_diagnose_names_an_effect_on_the_circuit_file(files, tmp_path, capsys):
    rig_path, circuit_path = files
    data = generate(read_rig(rig_path), "multisine", {"coulomb_friction": {"mu": 200.0}},
                    seed=0, duration=0.4, rate=250.0)
    write_time_series(tmp_path / "data.csv", data)
    out = tmp_path / "diag"
    assert main(["diagnose", str(tmp_path / "data.csv"), "--rig", str(circuit_path),
                 "--out", str(out), "--effects", "coulomb_friction", "--no-figures"]) == 0
    log = capsys.readouterr().out
    assert (f"{circuit_path}: the record sets the command and the initial state; not used: "
            "circuit.elements.valve.command, circuit.nodes.A.initial_pressure, "
            "circuit.nodes.B.initial_pressure") in log
    rep = json.loads((out / "diagnosis.json").read_text())
    assert rep["effect"] == "coulomb_friction"
    mu = rep["parameters"]["coulomb_friction.mu"]
    assert abs(mu["value"] - 200.0) < 4 * mu["standard_error"]
