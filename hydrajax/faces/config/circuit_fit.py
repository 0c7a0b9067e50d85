"""A circuit fit configuration (``kind = "circuit"``, e.g. ``sweeps/fit_supply_circuit.toml``).

::

    kind = "circuit"
    circuit = "circuits/supply_rig.toml"      # a [circuit] file, relative to this file

    [data]
    file = "data/supply_rig_record.csv"       # relative to the current directory
    time = "t"                                # the time column [s] (default "t")
    time_unit = "s"

    [[channels]]                              # one per measured series
    output = "S.P"                            # a state or output of the circuit
    column = "P_S"                            # its column in the record
    unit = "bar"                              # the column's unit (default: SI)
    sigma = "0.2 bar"                         # its noise level

    [[parameters]]                            # one per fitted value
    path = "elements.relief.flow_gradient"    # a netlist path (hydrajax run's axes)
    lower = "1e-11 m^3/(s Pa)"
    upper = "1e-8 m^3/(s Pa)"
    scale = "log"                             # or "linear"
    start = "3e-10 m^3/(s Pa)"                # default: the circuit file's value

    [solver]                                  # the simulation (as in a sweep)
    name = "tsit5"
    rtol = 1e-8
    atol = 1e-9
    max_steps = 100000

    [fit]                                     # the least-squares solve
    rtol = 1e-8
    atol = 1e-8
    max_steps = 50

:func:`load_circuit_fit` checks the file, reads the circuit and the record,
converts every quantity to the SI unit of the path or output it belongs to,
and reports every problem at once, one line each, naming the file and key.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Literal

import numpy as np
import pydantic
from pydantic import StrictFloat, StrictInt, StrictStr

from ..._checks import ParameterError
from ...io.cells import finite_number
from ...io.errors import DataError
from ...io.schema import ConfigError, Strict, load
from ...io.tables import read_csv_table
from ...kernel.solver import SolverSettings
from ...systems.netlist import Netlist
from ...units import QuantityError, factor, to_si
from ...workflows.fitting import FitSettings
from ...workflows.fitting.circuit_record import CircuitParameter, CircuitRecord, RecordChannel
from .circuit import read_circuit_file
from .schema import SolverConfig

Quantity = StrictFloat | StrictInt | StrictStr
#: Fewest rows of a record.
MIN_ROWS = 3


class DataTable(Strict):
    """``[data]``: the record (a CSV file with a header row)."""

    file: StrictStr
    time: StrictStr = "t"
    time_unit: StrictStr = "s"


class ChannelTable(Strict):
    """``[[channels]]``: a measured state or output."""

    output: StrictStr
    column: StrictStr
    unit: StrictStr | None = None
    sigma: Quantity


class ParameterTable(Strict):
    """``[[parameters]]``: a netlist value to fit."""

    path: StrictStr
    lower: Quantity | None = None
    upper: Quantity | None = None
    scale: Literal["log", "linear"] = "log"
    start: Quantity | None = None


class FitTable(Strict):
    """``[fit]``: solver and tolerances (no defaults for the tolerances)."""

    solver: StrictStr = "levenberg_marquardt"
    rtol: StrictFloat = pydantic.Field(gt=0)
    atol: StrictFloat = pydantic.Field(gt=0)
    max_steps: StrictInt = pydantic.Field(gt=0)


class CircuitFitFile(Strict):
    """A circuit fit configuration (module doc)."""

    kind: Literal["circuit"]
    circuit: StrictStr
    data: DataTable
    channels: list[ChannelTable] = pydantic.Field(min_length=1)
    parameters: list[ParameterTable] = pydantic.Field(min_length=1)
    solver: SolverConfig
    fit: FitTable


@dataclasses.dataclass(frozen=True)
class CircuitFitConfig:
    """A loaded circuit fit configuration, everything in SI.

    Attributes:
        path: the configuration file.
        circuit_file: the circuit file it names.
        netlist: the circuit.
        record: the measured channels.
        parameters: what to fit.
        solver: the simulation settings.
        fit: the least-squares settings.
    """

    path: Path
    circuit_file: Path
    netlist: Netlist
    record: CircuitRecord
    parameters: tuple[CircuitParameter, ...]
    solver: SolverSettings
    fit: FitSettings


def _read_record(path: Path, config: Path, tables: CircuitFitFile, units: dict,
                 problems: list) -> CircuitRecord | None:
    try:
        header, rows = read_csv_table(path)
    except DataError as err:
        problems.append(f"{config}: data.file: {err}")
        return None
    wanted = [("data.time", tables.data.time)] + [
        (f"channels[{i}].column", ch.column) for i, ch in enumerate(tables.channels)]
    for key, column in wanted:
        if column not in header:
            problems.append(f"{config}: {key}: no column {column!r} in {path}; its columns "
                            f"are {list(header)}")
    if len(rows) < MIN_ROWS:
        problems.append(f"{config}: data.file: {path} has {len(rows)} data row(s); at least "
                        f"{MIN_ROWS} are needed")
    if problems:
        return None

    def column(name):
        j = header.index(name)
        out = np.empty(len(rows))
        for i, row in enumerate(rows):
            cell = row[j] if j < len(row) else ""
            if not cell.strip():
                raise DataError(f"{path}, line {i + 2}, column {name!r}: the cell is empty")
            out[i] = finite_number(cell, path, i + 2, name, DataError)
        return out

    def scale(key, unit, si):
        try:
            return factor(unit, si)
        except Exception:  # pint: undefined unit or dimensionality
            problems.append(f"{config}: {key}: unit = {unit!r}; expected a unit convertible to "
                            f"{si}")
            return None

    k_t = scale("data.time_unit", tables.data.time_unit, "s")
    t = column(tables.data.time) * (k_t or 1.0)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        problems.append(f"{path}, line {j + 2}, column {tables.data.time!r}: t = {t[j]:g} s "
                        f"after {t[j - 1]:g} s; the time must increase")
    if t[0] < 0:
        problems.append(f"{path}, line 2, column {tables.data.time!r}: t = {t[0]:g} s; the "
                        "record's time counts from the circuit's initial state at t = 0, so "
                        "it must be >= 0")
    channels = []
    for i, ch in enumerate(tables.channels):
        si = units.get(ch.output)
        if si is None:
            problems.append(f"{config}: channels[{i}].output: {ch.output!r} is not a state or "
                            f"output of the circuit; expected one of: {', '.join(units)}")
            continue
        k = 1.0 if ch.unit is None else scale(f"channels[{i}].unit", ch.unit, si)
        if k is None:
            continue
        try:
            sigma = to_si(ch.sigma, ch.unit or si) * k
        except QuantityError as err:
            problems.append(f"{config}: channels[{i}].sigma: {err}")
            continue
        if not sigma > 0:
            problems.append(f"{config}: channels[{i}].sigma: expected > 0 (got {ch.sigma!r})")
            continue
        channels.append(RecordChannel(ch.output, ch.column, column(ch.column) * k, sigma, si))
    if problems:
        return None
    return CircuitRecord(str(path), hashlib.sha256(path.read_bytes()).hexdigest(), t,
                         tuple(channels))


def load_circuit_fit(path, data_override=None) -> CircuitFitConfig:
    """The checked configuration at ``path``; ``data_override`` replaces ``[data] file``.

    Raises:
        ConfigError: one line per problem, ``FILE: key.path: expected … (got …)``.
        DataError: an unreadable record cell.
    """
    path = Path(path)
    tables = load(CircuitFitFile, path)
    circuit_file = path.parent / tables.circuit
    try:
        netlist, _ = read_circuit_file(circuit_file)
    except ConfigError as err:
        raise ConfigError(f"{path}: circuit: {err}") from None
    table = netlist.parameters()
    system = netlist.system()
    units = dict(zip(system.state_names, system.prepared().state_units))
    units.update(system.output_units)
    problems: list[str] = []
    parameters = []
    for i, p in enumerate(tables.parameters):
        if p.path not in table:
            problems.append(f"{path}: parameters[{i}].path: {p.path!r} is not a parameter of "
                            f"{circuit_file.name}; expected one of: {', '.join(table)}")
            continue
        unit = table[p.path][0]
        values = {}
        for side in ("lower", "upper", "start"):
            given = getattr(p, side)
            if given is None:
                values[side] = None
                continue
            try:
                values[side] = to_si(given, unit)
            except QuantityError as err:
                problems.append(f"{path}: parameters[{i}].{side}: {err}")
        if len(values) == 3:
            parameters.append(CircuitParameter(p.path, values["lower"], values["upper"],
                                               p.scale, values["start"]))
    data = Path(data_override) if data_override is not None else Path(tables.data.file)
    record = _read_record(data, path, tables, units, problems)
    try:
        solver = SolverSettings(tables.solver.name, tables.solver.rtol, tables.solver.atol,
                                tables.solver.max_steps, tables.solver.dt0)
        fit = FitSettings(tables.fit.rtol, tables.fit.atol, tables.fit.max_steps,
                          solver=tables.fit.solver)
    except (ParameterError, ValueError) as err:
        problems.append(f"{path}: {err}")
    if problems:
        raise ConfigError("\n".join(problems))
    return CircuitFitConfig(path, circuit_file, netlist, record, tuple(parameters), solver, fit)
