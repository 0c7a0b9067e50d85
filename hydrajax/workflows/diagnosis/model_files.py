"""The model files written by ``hydrajax diagnose`` and the predictions of ``hydrajax predict``.

Two formats, both registered with :mod:`hydrajax.io.model_files` when the
diagnosis package is imported (SI units throughout):

* :data:`RIG_FORMAT` (``hydrajax.diagnosed_rig.v1``): ``[rig]`` (the fields of
  the :class:`~.rig.Rig`), ``[model]`` (the augmented model's values, one key per
  diagnosis parameter, :data:`MODEL_KEYS`; ``spool_lag``; the ``effects`` added)
  and ``[initial]`` (the state fitted at the diagnosed record's first row). The
  model is rebuilt from the rig's baseline plant by writing each value to the
  plant path the diagnosis gives its parameter; its prediction simulates the
  input record (:func:`predict_rig`).
* :data:`VALVE_FORMAT` (``hydrajax.diagnosed_valve.v1``): ``[valve]`` (the
  fields of the Chapter 4 :class:`~hydrajax.LeakyServovalve`, input = current [A]),
  ``[effects]`` (the static effects' values and the ``added`` names) and
  ``[conditions]``; its prediction gives Q_S and P_L at the input currents
  (:func:`predict_valve`).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax.numpy as jnp
import numpy as np
import pydantic
from pydantic import StrictStr

from ...components.supply import Supply
from ...io.model_files import ModelFormat, PredictOptions, Prediction, register_format
from ...io.schema import ConfigError, Quantity, Strict, load, write_toml
from ...io.tables import read_csv_table, read_quantity_column
from ...kernel.simulate import simulate
from ...kernel.status import Status
from ...systems.effect_plant import EffectPlant
from ..fitting import FitParameter, ParameterSet, ValveTestModel
from ..fitting.bench import sweep_direction
from ..fitting.servovalve_bench import LeakyServovalveTable
from .data import CylinderTable, FitNames, LoadTable, OptionsTable, SupplyTable, ValveTable
from .data import read_time_series
from .effects import RATE_EFFECTS, SYSTEM_EFFECTS, system_effects
from .records import (
    CHANNEL_UNITS,
    CHANNELS,
    COMMAND_COLUMNS,
    OUTPUT_CHANNELS,
    REFERENCE_SETTINGS,
    STATE_COLUMNS,
    TimeSeries,
)
from .rig import CALIBRATION_PARAMETERS, DEFAULT_FIT, Rig
from .static import StaticBenchModel
from .time_series import INITIAL_STATE, plant_for

RIG_FORMAT = "hydrajax.diagnosed_rig.v1"
VALVE_FORMAT = "hydrajax.diagnosed_valve.v1"
WRITTEN_BY = "hydrajax diagnose"

#: ``[model]`` keys of a rig model -> the diagnosis parameter each holds: a rig-file
#: name (:data:`~.rig.CALIBRATION_PARAMETERS`; ``command_gain`` is x_cmd per unit of
#: the command, 1 for a spool-position record and m/A for a current record) or
#: ``effect.parameter`` of the effect library.
MODEL_KEYS = {
    "alpha": "valve.alpha",
    "command_gain": "valve.current_gain",
    "beta": "cylinder.beta",
    "b": "load.b",
    "m": "load.m",
    "k": "load.k",
    "lap": "valve_lap.lap",
    "null_opening": "valve_leakage.x0",
    "leakage_gain": "valve_leakage.k",
    "cylinder_leakage": "cylinder_leakage.R_ip",
    "coulomb_friction": "coulomb_friction.mu",
    "air_content": "entrained_air.X_air",
    "spool_time_constant": "spool_dynamics.tau",
}


# --- schemas -------------------------------------------------------------------------


class RigTable(SupplyTable, ValveTable, CylinderTable, LoadTable, OptionsTable):
    """``[rig]`` of a rig model: the fields of a :class:`~.rig.Rig` in one table."""

    fit: FitNames = DEFAULT_FIT

    def rig(self) -> Rig:
        return Rig(**self.model_dump())


ModelTable = pydantic.create_model(
    "ModelTable", __base__=Strict,
    __doc__="``[model]`` of a rig model: one SI value per :data:`MODEL_KEYS` entry.",
    # command_gain: files written before current records all hold a spool-position command
    **{key: (float, 1.0 if key == "command_gain" else ...) for key in MODEL_KEYS},
    spool_lag=(bool, False), effects=(list[StrictStr], []),
    command=(Literal[COMMAND_COLUMNS], "xv"))  # type: ignore[valid-type]

InitialTable = pydantic.create_model(
    "InitialTable", __base__=Strict,
    __doc__="``[initial]`` of a rig model: x_p [m], v_p [m/s], P_1, P_2 [Pa].",
    **{key: (Quantity(unit), ...) for key, (_, unit) in INITIAL_STATE.items()})


class RigModelFile(Strict):
    """A rig model (:data:`RIG_FORMAT`)."""

    format: Literal[RIG_FORMAT]  # type: ignore[valid-type]
    rig: RigTable
    model: ModelTable  # type: ignore[valid-type]
    initial: InitialTable | None = None  # type: ignore[valid-type]


class StaticEffectsTable(Strict):
    """``[effects]`` of a valve model: x_b [A], h [A], Q_p [m³/s], τ_i [s], τ_Q [s],
    C [m³/Pa] and the effects added."""

    null_bias: Quantity("A") = 0.0
    hysteresis: Quantity("A") = 0.0
    pilot_leakage: Quantity("m^3/s") = 0.0
    input_lag: Quantity("s", ge=0) = 0.0
    flow_meter_lag: Quantity("s", ge=0) = 0.0
    port_capacitance: Quantity("m^3/Pa", ge=0) = 0.0
    added: list[StrictStr] = []


class ConditionsTable(Strict):
    """``[conditions]`` of a valve model; ``sample_rate``: rows per second of the
    diagnosed bench files (absent: static curves)."""

    supply_pressure: Quantity("Pa", gt=0)
    return_pressure: Quantity("Pa", ge=0) = 0.0
    rated_current: Quantity("A", gt=0)
    sample_rate: Quantity("Hz", gt=0) | None = None


class ValveModelFile(Strict):
    """A static valve model (:data:`VALVE_FORMAT`)."""

    format: Literal[VALVE_FORMAT]  # type: ignore[valid-type]
    valve: LeakyServovalveTable
    effects: StaticEffectsTable = StaticEffectsTable()
    conditions: ConditionsTable


# --- rig models ------------------------------------------------------------------------


def model_parameters(rig: Rig) -> list[FitParameter]:
    """One :class:`FitParameter` per :data:`MODEL_KEYS` entry, at the plant path the
    diagnosis gives that parameter (the rig's calibration paths and the effects' targets)."""
    where = dict(CALIBRATION_PARAMETERS)
    for effect in system_effects(rig):
        for p in effect.parameters:
            where[f"{effect.name}.{p.name}"] = (p.target, p.unit)
    return [FitParameter(key, where[name][0], unit=where[name][1])
            for key, name in MODEL_KEYS.items()]


def _initial_parameters() -> list[FitParameter]:
    return [FitParameter(key, path, unit=unit) for key, (path, unit) in INITIAL_STATE.items()]


def _values(plant, parameters) -> dict:
    pset = ParameterSet.resolve(plant, parameters)
    return {k: float(v) for k, v in zip(pset.names, pset.read(plant))}


def _inserted(plant, parameters, values: dict):
    pset = ParameterSet.resolve(plant, parameters)
    return pset.insert(plant, jnp.asarray([float(values[k]) for k in pset.names]))


def write_rig_model(path, rig: Rig, model: EffectPlant, effects, command: str = "xv") -> None:
    """Write the augmented rig ``model`` (an :class:`EffectPlant` of ``rig``) with the
    names of the ``effects`` added (:data:`RIG_FORMAT`); ``command``: the command column
    of the diagnosed record (``"xv"`` or ``"i"``), which a predicted record must have."""
    data = {
        "format": RIG_FORMAT,
        "rig": {k: v for k, v in dataclasses.asdict(rig).items() if v is not None},
        "model": _values(model, model_parameters(rig))
        | {"spool_lag": bool(model.spool_lag), "effects": list(effects), "command": command},
        "initial": _values(model, _initial_parameters()),
    }
    write_toml(path, data, "Augmented rig model written by `hydrajax diagnose` (SI units).\n"
                           "[initial]: the state at the first row fitted to the diagnosed "
                           "record\n(`predict --initial-state model`).")


def read_rig_model(path, data: TimeSeries, initial_state: str = "data") -> tuple[Rig, EffectPlant]:
    """(rig, augmented plant driven by ``data``'s x_v) from a rig model file.

    ``initial_state``: ``"data"`` starts at rest at the mean of the record's first
    rows (:func:`~.time_series.plant_for`), ``"model"`` from the file's ``[initial]``."""
    return _rig_model(load(RigModelFile, path), path, data, initial_state)


def _rig_model(f: RigModelFile, path, data, initial_state):
    rig = f.rig.rig()
    if data.command_column != f.model.command:
        raise ConfigError(f"{path}: model.command = {f.model.command!r}: the model was "
                          f"diagnosed on a record commanded by {f.model.command!r}, and "
                          f"{data.source} has {data.command_column!r}; its command gain "
                          "holds for that command only")
    plant = _inserted(plant_for(rig, data), model_parameters(rig), f.model.model_dump())
    if f.model.spool_lag:
        plant = SYSTEM_EFFECTS["spool_dynamics"](rig).refit_variant(plant)
    if initial_state == "model":
        if f.initial is None:
            raise ConfigError(f"{path}: initial: --initial-state model needs an [initial] table "
                              f"with {', '.join(INITIAL_STATE)} (written by `hydrajax diagnose`)")
        plant = _inserted(plant, _initial_parameters(), f.initial.model_dump())
    elif initial_state != "data":
        raise ConfigError(f"{path}: --initial-state {initial_state!r}: expected 'data' or 'model'")
    return rig, plant


def predict_rig(model_path, input_path, options: PredictOptions) -> Prediction:
    """Simulate a rig model on the record ``input_path`` (``t``, the command ``xv`` or
    ``i``, and the measured channels, :func:`~.data.read_time_series`)
    (adaptive solve at :data:`~.records.REFERENCE_SETTINGS`): x_p, P_1, P_2 at its
    times, and ``Q``, ``F`` where the record measures them. ``options.initial_state``
    as for :func:`read_rig_model`; the status line names the solver status."""
    f = load(RigModelFile, model_path)
    data = read_time_series(input_path, f.rig.rig())
    header, rows = read_csv_table(input_path)
    _, plant = _rig_model(f, model_path, data, options.initial_state)
    res = simulate(plant, jnp.asarray(data.t - data.t[0]), REFERENCE_SETTINGS)
    y = np.asarray(res.states)
    predicted = {c: (y[:, k], u) for c, k, u in zip(CHANNELS, STATE_COLUMNS, CHANNEL_UNITS)}
    for c in data.channel_columns[3:]:  # a measured flow or rod force: the plant's output
        name, output, unit = OUTPUT_CHANNELS[c]
        predicted[name] = (np.asarray(res.outputs[output]), unit)
    return Prediction(header, rows, predicted, f"status {Status(int(res.status)).name}")


# --- static valve models ------------------------------------------------------------


def write_valve_model(path, model: StaticBenchModel, supply_pressure: float,
                      rated_current: float, effects, sample_rate: float | None = None) -> None:
    """Write the augmented bench ``model`` with the names of the ``effects`` added
    (:data:`VALVE_FORMAT`); ``supply_pressure`` [Pa], ``rated_current`` [A],
    ``sample_rate`` [Hz] of the diagnosed files (``None``: static curves)."""
    valve = model.test.valve
    conditions = {"supply_pressure": float(supply_pressure), "return_pressure": 0.0,
                  "rated_current": float(rated_current)}
    if sample_rate is not None:
        conditions["sample_rate"] = float(sample_rate)
    data = {
        "format": VALVE_FORMAT,
        "valve": LeakyServovalveTable.of(valve),
        "effects": {f: float(getattr(model, f)) for f in StaticEffectsTable.model_fields
                    if f != "added"} | {"added": list(effects)},
        "conditions": conditions,
    }
    write_toml(path, data, "Augmented servovalve model written by `hydrajax diagnose` (Chapter "
                           "4 leakage\nmodel plus the effects found). SI units; the valve input "
                           "is the current [A].")


def read_valve_model(path) -> tuple[StaticBenchModel, Supply, float, float | None]:
    """(bench model, supply of the leakage and pressure tests, rated current [A],
    sample rate of the diagnosed files [Hz] or ``None``)."""
    f = load(ValveModelFile, path)
    valve = f.valve.build()
    effects = f.effects.model_dump(exclude={"added"})
    c = f.conditions
    return (StaticBenchModel(ValveTestModel(valve), **effects),
            Supply(c.supply_pressure, c.return_pressure), c.rated_current, c.sample_rate)


def predict_valve(model_path, input_path, options: PredictOptions) -> Prediction:
    """Q_S and P_L of a valve model at the currents of ``input_path`` (a bench export
    or a CSV with a current column, :func:`~hydrajax.io.tables.read_quantity_column`);
    the sweep direction of each row comes from the file order.

    With a sample rate (``--rate``, else the model file's) the rows are simulated in
    file order at that rate, starting at rest at the first row; a model with a rate
    effect (a lag, the port capacitance) needs one."""
    model, supply, _, file_rate = read_valve_model(model_path)
    if options.initial_state != "data":
        raise ConfigError(f"{model_path}: --initial-state {options.initial_state} applies to "
                          "rig models only (this is a static valve model)")
    if options.rate is not None and not (np.isfinite(options.rate) and options.rate > 0):
        raise ConfigError(f"--rate {options.rate}: expected rows per second > 0 [Hz]")
    rate = options.rate if options.rate is not None else file_rate
    on = [name for name in RATE_EFFECTS if float(getattr(model, name)) != 0.0]
    if on and rate is None:
        raise ConfigError(f"{model_path}: the model has rate effects {on}, so the rows of "
                          f"{input_path} are simulated in file order: give their sample rate "
                          "with --rate HZ")
    header, rows, x = read_quantity_column(input_path, "current", options.column)
    d = sweep_direction(x)
    dt = None if rate is None else 1.0 / rate
    status = "" if rate is None else f"rows simulated in file order at {rate:g} Hz"
    return Prediction(header, rows, {
        "Q_S": (np.asarray(model.internal_leakage(x, d, supply, dt)), "m^3/s"),
        "P_L": (np.asarray(model.load_pressure(x, d, supply, dt)), "Pa")}, status)


RIG_MODEL = register_format(ModelFormat(RIG_FORMAT, WRITTEN_BY, predict_rig))
VALVE_MODEL = register_format(ModelFormat(VALVE_FORMAT, WRITTEN_BY, predict_valve))
