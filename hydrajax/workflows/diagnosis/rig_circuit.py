"""A circuit as the rig of a diagnosis: a directional valve driving a cylinder and its load.

The diagnosis library's effects (valve lap and leakage, spool dynamics,
cross-port leakage, Coulomb friction, entrained air) attach to one valve and
one actuator of a valve–cylinder–load rig (:class:`~.rig.Rig`,
:class:`~hydrajax.systems.effect_plant.EffectPlant`). A circuit whose elements
are exactly that — one ``directional_valve`` between two ideal sources (P, T)
and the two chambers of one ``cylinder`` — is such a rig, and
:func:`rig_file_of_netlist` reads it as one:

* P_S, P_R: the sources on the valve's P and T ports (``sources.<name>``);
* α, L: the valve's ``flow_coefficient`` and ``spool_stroke``;
* A_1, A_2: the cylinder's ``area_A``, ``area_B`` (chamber 1 is port A, fed for
  x_v > 0);
* V_10 = the cylinder's ``volume_A`` + ``nodes.<A>.volume`` (and V_20 for B): the
  node is the chamber;
* S: the cylinder's ``stroke``; β: ``fluid.bulk_modulus``;
* m, k: the cylinder's ``mass`` and ``stiffness``; b = its ``damping`` +
  ``viscous_friction`` (both are forces −b ẋ_p);
* v_s of the Coulomb candidate: the cylinder's ``friction_velocity`` when > 0.

Everything the diagnosis would find is refused when the circuit already has it
(laps, a laminar transition, cross-port leakage, Coulomb or Stribeck friction,
entrained air): the baseline is the circuit without those effects, and the
search adds them. So are what the rig cannot represent (any other element, a
controller, a node fluid of its own, an external force, a P/T port on a node,
an A/B port on a source, crossed ports). Each
refusal names the file, the key path and what the diagnosis expects. The
record gives the command and the initial state: a command or an initial value
in the circuit is not used (:func:`rig_file_of_netlist` returns what it set
aside, for the log).

The ``[diagnosis]`` table of the same file holds what a rig file's ``[fit]``,
``[options]``, ``[noise]`` and ``[channels]`` tables and ``valve.rated_current`` hold.
"""

from __future__ import annotations

import pydantic

from ...io.schema import ConfigError, Quantity, Strict, error_lines, validate
from ...systems.netlist import Netlist
from .data import ChannelsTable, FitTable, NoiseTable, OptionsTable, RigFile

#: Cylinder and valve parameters that are diagnosis effects: off in the baseline.
EFFECTS_IN_THE_CIRCUIT = {
    "directional_valve": {"lap_PA": "valve_lap", "lap_PB": "valve_lap", "lap_AT": "valve_lap",
                          "lap_BT": "valve_lap", "transition_pressure": None},
    "cylinder": {"leakage_coefficient": "cylinder_leakage",
                 "coulomb_friction": "coulomb_friction", "stribeck_friction": None},
}
#: Initial values and signals the record replaces.
SET_BY_THE_RECORD = ("initial_position", "initial_velocity")


class DiagnosisTable(Strict):
    """``[diagnosis]`` of a circuit file: the rig file's ``[fit]``, ``[options]``,
    ``[noise]``, ``[channels]`` and the valve's rated current."""

    fit: FitTable = FitTable()
    options: OptionsTable = OptionsTable()
    noise: NoiseTable = NoiseTable()
    channels: ChannelsTable | None = None
    rated_current: Quantity("A", gt=0) | None = None


def rig_file_of_netlist(netlist: Netlist, diagnosis: dict | None, file) -> tuple[RigFile, list]:
    """The :class:`~.data.RigFile` of a valve–cylinder–load circuit (module doc) and
    the list of circuit entries the record replaces (``"elements.valve.command"``, …).

    ``diagnosis``: the file's ``[diagnosis]`` table (or ``None``); ``file`` names the
    file in messages. A circuit that is not such a rig raises
    :class:`~hydrajax.io.schema.ConfigError` with one line per problem."""
    lines = []

    def bad(path, message):
        lines.append(f"{file}: circuit.{path}: {message}")

    try:
        table = DiagnosisTable.model_validate(diagnosis or {})
    except pydantic.ValidationError as err:
        lines += error_lines(err, DiagnosisTable, file, prefix="diagnosis.")
        table = None
    kinds = {}
    for name, spec in netlist.elements.items():
        kinds.setdefault(spec.kind, []).append(name)
    for kind in sorted(set(kinds) - {"directional_valve", "cylinder"}):
        for name in kinds[kind]:
            bad(f"elements.{name}", f"a {kind} is not part of a diagnosis rig; the diagnosis "
                                    "takes one directional_valve between two sources and one "
                                    "cylinder on its A and B ports")
    for kind in ("directional_valve", "cylinder"):
        found = kinds.get(kind, [])
        if len(found) != 1:
            bad("elements", f"expected exactly one {kind} (got {len(found)}"
                            + (f": {', '.join(found)})" if found else ")"))
    for valve in netlist.controllers:
        bad(f"controllers.{valve}", "a diagnosis drives the valve with the record's command; "
                                    "remove the controller")
    if lines:
        raise ConfigError("\n".join(lines))
    (valve,), (cyl,) = kinds["directional_valve"], kinds["cylinder"]
    vs, cs = netlist.elements[valve], netlist.elements[cyl]
    for (name, spec) in ((valve, vs), (cyl, cs)):
        for key, effect in EFFECTS_IN_THE_CIRCUIT[spec.kind].items():
            if spec.values.get(key, 0.0) != 0.0:
                found = (f"the diagnosis finds it (effect {effect})" if effect
                         else "the diagnosis plant does not have it")
                bad(f"elements.{name}.{key}", f"expected 0 in the baseline: {found} "
                                              f"(got {spec.values[key]!r})")
    for role in ("P", "T"):
        if vs.ports[role] not in netlist.sources:
            bad(f"elements.{valve}.{role}", f"expected a source (an ideal pressure); the "
                                            f"diagnosis rig has no supply circuit "
                                            f"(got node {vs.ports[role]!r})")
    for role in ("A", "B"):
        if vs.ports[role] not in netlist.nodes:
            bad(f"elements.{valve}.{role}", f"expected a node (a chamber of the cylinder); "
                                            f"got source {vs.ports[role]!r}")
        elif cs.ports[role] != vs.ports[role]:
            bad(f"elements.{cyl}.{role}", f"expected node {vs.ports[role]!r}, the valve's "
                                          f"{role} port: in the diagnosis rig the valve feeds "
                                          f"the chambers directly (got {cs.ports[role]!r})")
    if cs.values["force"] != 0.0:
        bad(f"elements.{cyl}.force", f"expected 0: the diagnosis rig has no external force "
                                     f"(got {cs.values['force']!r})")
    if netlist.fluid.get("air_content", 0.0) != 0.0:
        bad("fluid.air_content", "expected 0 in the baseline: the diagnosis finds it (effect "
                                 f"entrained_air) (got {netlist.fluid['air_content']!r})")
    for n, own in netlist.nodes.items():
        for key in set(own) - {"volume", "initial_pressure"}:
            bad(f"nodes.{n}.{key}", "expected the circuit's fluid: the diagnosis rig has one "
                                    "fluid")
    velocity = cs.values["friction_velocity"]
    if table is not None and velocity > 0 and "friction_velocity" in (diagnosis or {}).get(
            "options", {}):
        bad(f"elements.{cyl}.friction_velocity", "given twice: here and in "
                                                 "diagnosis.options.friction_velocity")
    if lines:
        raise ConfigError("\n".join(lines))

    def volume(role):  # the port is a node (checked above)
        return cs.values[f"volume_{role}"] + netlist.nodes[cs.ports[role]]["volume"]

    options = table.options.model_dump() | ({"friction_velocity": velocity} if velocity > 0
                                            else {})
    raw = {
        "supply": {"PS": netlist.sources[vs.ports["P"]], "PR": netlist.sources[vs.ports["T"]]},
        "valve": {"alpha": vs.values["flow_coefficient"], "L": vs.values["spool_stroke"],
                  "rated_current": table.rated_current},
        "cylinder": {"A1": cs.values["area_A"], "A2": cs.values["area_B"], "V10": volume("A"),
                     "V20": volume("B"), "stroke": cs.values["stroke"],
                     "beta": netlist.fluid["bulk_modulus"]},
        "load": {"m": cs.values["mass"], "b": cs.values["damping"] + cs.values["viscous_friction"],
                 "k": cs.values["stiffness"]},
        "fit": table.fit.model_dump(),
        "options": options,
        "noise": table.noise.model_dump(),
        "channels": None if table.channels is None else table.channels.model_dump(),
    }
    rig_file = validate(RigFile, raw, f"{file} (the circuit read as a rig)")
    replaced = []
    if vs.command is not None:
        replaced.append(f"elements.{valve}.command")
    replaced += [f"elements.{cyl}.{k}" for k in SET_BY_THE_RECORD if cs.values.get(k, 0.0) != 0.0]
    replaced += [f"nodes.{vs.ports[role]}.initial_pressure" for role in ("A", "B")]
    return rig_file, replaced
