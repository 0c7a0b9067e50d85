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
:func:`write_circuit_model` writes the fitted model file
(``hydrajax.fitted_circuit.v1``); ``hydrajax predict`` reads it back
(:data:`MODEL_FORMAT`): the circuit file with the fitted values, simulated at
the times of the input's ``t`` column [s] (or of ``--rate``), adding each
fitted channel's output.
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
from ...io.model_files import ModelFormat, Prediction, PredictOptions, register_format
from ...io.schema import ConfigError, Strict, load, read_toml, write_toml
from ...io.tables import read_csv_table
from ...kernel.simulate import simulate
from ...kernel.solver import SolverSettings
from ...kernel.status import Status
from ...systems.netlist import Netlist
from ...units import QuantityError, factor, to_si
from ...workflows.fitting import FitSettings
from ...workflows.fitting.circuit_record import (
    CircuitFit,
    CircuitParameter,
    CircuitRecord,
    RecordChannel,
    measurable_units,
)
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
    units = measurable_units(netlist)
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


#: The ``format`` of a fitted circuit's model file.
FORMAT = "hydrajax.fitted_circuit.v1"


def write_circuit_model(path: Path, config: CircuitFitConfig, fit: CircuitFit) -> dict:
    """Write the model file of ``fit`` (every value with its standard error, the
    misfit per channel, the solver, the record's provenance); returns its
    contents with the correlation matrix added (for ``summary.json``)."""
    summary = {"format": FORMAT, "circuit": str(config.circuit_file)}
    summary |= fit.as_dict() | {
        "solver": {"name": config.solver.solver, "rtol": float(config.solver.rtol),
                   "atol": float(config.solver.atol), "max_steps": config.solver.max_steps},
        "data": {"file": config.record.path, "sha256": config.record.sha256,
                 "rows": int(config.record.t.size)}}
    write_toml(path, {k: v for k, v in summary.items() if k != "correlation"},
               comment=f"Circuit values fitted by hydrajax fit {config.path}")
    return summary


def _predict(model: Path, input_path: Path, options: PredictOptions) -> Prediction:
    options.reject_unused(model, "a fitted circuit", uses=("column", "rate"))
    raw = read_toml(model)
    try:
        circuit_file = Path(raw["circuit"])
        values = {p: float(v["value"]) for p, v in raw["parameters"].items()}
        outputs = {name: v["unit"] for name, v in raw["channels"].items()}
        s = raw["solver"]
        solver = SolverSettings(s["name"], s["rtol"], s["atol"], s["max_steps"])
    except (KeyError, TypeError, ValueError) as err:
        raise ConfigError(f"{model}: not a complete {FORMAT} file ({err!r} missing or "
                          "unreadable); write it again with hydrajax fit") from None
    netlist, _ = read_circuit_file(circuit_file)
    unknown = [p for p in values if p not in netlist.parameters()]
    if unknown:
        raise ConfigError(f"{model}: parameters: {unknown} are not parameters of "
                          f"{circuit_file} (has the circuit file changed since the fit?)")
    header, rows = read_csv_table(input_path)
    column = options.column or "t"
    if options.rate is not None:
        if not options.rate > 0:
            raise ConfigError(f"--rate {options.rate}: expected a sample rate > 0 [Hz]")
        t = np.arange(len(rows)) / options.rate
    elif column in header:
        j = header.index(column)
        t = np.asarray([finite_number(r[j] if j < len(r) else "", input_path, i + 2, column,
                                      DataError) for i, r in enumerate(rows)])
    else:
        raise DataError(f"{input_path}: no time column {column!r} in {list(header)}; name it "
                        "with --column, or give --rate HZ for rows at equal intervals from t = 0")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size or (t.size and t[0] < 0):
        j = int(bad[0]) + 1 if bad.size else 0
        raise DataError(f"{input_path}, line {j + 2}, column {column!r}: t = {t[j]:g} s; the "
                        "time must be >= 0 (from the circuit's initial state) and increase")
    system = netlist.system(values)
    result = simulate(system, np.asarray(t, float), solver)
    predicted = {}
    for name, unit in outputs.items():
        if name in system.state_names:
            series = result.states[:, system.state_names.index(name)]
        else:
            series = result.outputs[name]
        predicted[name] = (np.asarray(series), unit)
    return Prediction(header, rows, predicted,
                      f"simulated {circuit_file.name} with the fitted values: "
                      f"{Status(int(result.status)).name}")


#: ``hydrajax predict`` on a fitted circuit's model file.
MODEL_FORMAT = register_format(ModelFormat(FORMAT, 'hydrajax fit (kind = "circuit")', _predict))
