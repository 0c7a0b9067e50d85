"""``--rig FILE`` of ``hydrajax diagnose`` and ``hydrajax design``: a rig file, or a
circuit file whose circuit is a valve–cylinder–load rig
(:mod:`hydrajax.workflows.diagnosis.rig_circuit`)."""

from __future__ import annotations

from pathlib import Path

from ...io.schema import ConfigError, read_toml, validate
from ...workflows.diagnosis.data import RigFile
from ...workflows.diagnosis.rig_circuit import rig_file_of_netlist
from .circuit import read_circuit

#: Top-level tables of a circuit file read as a rig.
CIRCUIT_RIG_KEYS = ("circuit", "diagnosis")


def read_rig_source(path: str | Path) -> tuple[RigFile, list[str]]:
    """The rig of ``path`` and the circuit entries the record replaces (empty for a
    rig file). A file with a ``[circuit]`` table is a circuit file, any other a rig
    file (``[supply]``, ``[valve]``, ``[cylinder]``, ``[load]``)."""
    raw = read_toml(path)
    if "circuit" not in raw:
        return validate(RigFile, raw, path), []
    unknown = sorted(set(raw) - set(CIRCUIT_RIG_KEYS))
    if unknown:
        raise ConfigError("\n".join(f"{path}: {k}: unknown key in a circuit file read as a rig; "
                                    f"expected one of: {', '.join(CIRCUIT_RIG_KEYS)}"
                                    for k in unknown))
    netlist, _ = read_circuit(raw["circuit"], path, driven=True)
    return rig_file_of_netlist(netlist, raw.get("diagnosis"), path)
