"""The servovalve bench fit: the Chapter 4 leakage model fitted to the three static
bench curves together, its configuration file and its model file.

* :class:`BenchFitFile`, :func:`load_config` — the fit configuration (TOML, e.g.
  ``sweeps/fit_servovalve_bench.toml``): data folder, test conditions, the
  curves with their noise levels, the starting point and the solver settings;
* :func:`fit_servovalve_bench` — reads the curves, fits (K, x_0, k) by least
  squares, computes the closed-form estimate of Section 4.4 and describes the
  misfit (:class:`BenchFit`);
* :func:`write_model_file`, :func:`read_model_file`, :func:`predict` — the
  model file ``hydrajax.fitted_valve.v1`` and its evaluation at new currents
  (registered with :func:`hydrajax.io.model_files.register_format`).

All values are SI; the valve input x is the current [A].
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pydantic

from ..._checks import ParameterError
from ...components.supply import Supply
from ...components.valves.identification import LeakageParameters
from ...components.valves.servo import LeakyServovalve
from ...io.bench_curves import BenchCurve, read_bench_curve
from ...io.model_files import ModelFormat, PredictOptions, Prediction, register_format
from ...io.schema import ConfigError, Quantity, Strict, load, write_toml
from ...io.tables import read_quantity_column
from . import leakage as lk
from .bench import BenchCurveData, closed_form_from_curves, describe_misfit
from .channels import ValveTestModel
from .solve import FitResult, FitSettings, fit

FORMAT = "hydrajax.fitted_valve.v1"

#: Data folder used when the configuration names none (relative to the current directory).
DEFAULT_FOLDER = "../shared/data/servovalve_bench"

#: The quantity on the y axis of each kind of bench curve (as read from the export).
CURVE_QUANTITY = {"leakage": "flow", "pressure_gain": "pressure", "flow_gain": "flow"}

#: Flow-gain unit of the symmetric model fitted to currents.
FLOW_GAIN_UNIT = "m^3/(s Pa^0.5 A)"


# --- configuration ----------------------------------------------------------------------


class DataTable(Strict):
    """``[data]``: ``folder`` holding the bench exports (``--data DIR`` overrides it)."""

    folder: str = DEFAULT_FOLDER


class ConditionsTable(Strict):
    """``[conditions]`` of the leakage and pressure-gain tests.

    Attributes:
        supply_pressure: P_S [Pa] (> 0).
        return_pressure: P_R [Pa] (>= 0, default 0).
        rated_current: I_max [A] (> 0), for the closed-form estimate (4.13).
    """

    supply_pressure: Quantity("Pa", gt=0)
    return_pressure: Quantity("Pa", ge=0) = 0.0
    rated_current: Quantity("A", gt=0)


class _CurveTable(Strict):
    """A ``[curves.NAME]`` table; ``kind`` defaults to NAME.

    Attributes:
        file: the bench export, relative to the data folder.
        sign: the bench's sign convention of the reading (1 or -1).
    """

    file: str
    sign: Literal[1, -1] = 1


class LeakageCurveTable(_CurveTable):
    """Total internal leakage Q_S(x), control ports blocked; ``sigma`` [m^3/s] (> 0)."""

    kind: Literal["leakage"]
    sigma: Quantity("m^3/s", gt=0)


class PressureGainCurveTable(_CurveTable):
    """Load pressure P_L(x), control ports blocked; ``sigma`` [Pa] (> 0)."""

    kind: Literal["pressure_gain"]
    sigma: Quantity("Pa", gt=0)


class FlowGainCurveTable(_CurveTable):
    """No-load control flow Q_L(x) at the valve drop ``pressure_drop`` [Pa] (> 0);
    ``sigma`` [m^3/s] (> 0)."""

    kind: Literal["flow_gain"]
    sigma: Quantity("m^3/s", gt=0)
    pressure_drop: Quantity("Pa", gt=0)


CurveTable = Annotated[LeakageCurveTable | PressureGainCurveTable | FlowGainCurveTable,
                       pydantic.Field(discriminator="kind")]


class StartTable(Strict):
    """``[start]``: starting point of the least-squares fit.

    Attributes:
        K: flow gain [m^3/(s Pa^0.5 A)] (> 0).
        x0: null opening [A] (> 0).
        k: leakage gain [1] (> 0).
    """

    K: Quantity(FLOW_GAIN_UNIT, gt=0) = 1e-5
    x0: Quantity("A", gt=0) = 1e-4
    k: Quantity("1", gt=0) = 0.3


class FitTable(Strict):
    """``[fit]``: solver and tolerances (no defaults for the tolerances)."""

    solver: str = "levenberg_marquardt"
    rtol: float
    atol: float
    max_steps: pydantic.StrictInt


class BenchFitFile(Strict):
    """A servovalve bench fit configuration (``sweeps/fit_servovalve_bench.toml``)."""

    data: DataTable = DataTable()
    conditions: ConditionsTable
    curves: dict[str, CurveTable]
    start: StartTable = StartTable()
    fit: FitTable

    @pydantic.field_validator("curves", mode="before")
    @classmethod
    def _kind_from_name(cls, tables):
        if not isinstance(tables, dict):
            return tables
        tables = {name: {"kind": name} | t if isinstance(t, dict) else t
                  for name, t in tables.items()}
        for name, t in tables.items():
            if isinstance(t, dict) and t["kind"] not in CURVE_QUANTITY:
                raise ValueError(f"expected the kind of [curves.{name}] (its name unless a "
                                 f"kind key is given) to be one of {list(CURVE_QUANTITY)} "
                                 f"(got {t['kind']!r})")
        return tables

    @pydantic.field_validator("curves")
    @classmethod
    def _every_kind(cls, curves):
        kinds = {c.kind for c in curves.values()}
        missing = [k for k in CURVE_QUANTITY if k not in kinds]
        if missing:
            raise ValueError(f"expected a curve of each kind {list(CURVE_QUANTITY)}; no "
                             f"{' or '.join(map(repr, missing))} curve (got {sorted(curves)})")
        return curves


@dataclasses.dataclass(frozen=True)
class BenchFitConfig:
    """A loaded fit configuration.

    Attributes:
        path: the configuration file.
        folder: the data folder (``[data] folder`` or its override), an existing folder.
        tables: the checked tables, quantities in SI units.
    """

    path: Path
    folder: Path
    tables: BenchFitFile

    def pressure_difference(self, curve) -> float:
        """The pressure across the valve in a curve's test [Pa]: P_S − P_R, or the
        valve drop of the flow test."""
        if curve.kind == "flow_gain":
            return curve.pressure_drop
        return self.tables.conditions.supply_pressure - self.tables.conditions.return_pressure

    def fit_settings(self) -> FitSettings:
        f = self.tables.fit
        try:
            return FitSettings(float(f.rtol), float(f.atol), f.max_steps, solver=f.solver)
        except ParameterError as e:
            raise ConfigError(f"{self.path}: fit: {e}") from None


def load_config(path, data_override=None) -> BenchFitConfig:
    """The checked configuration at ``path``; ``data_override`` replaces ``[data] folder``.

    Relative folders are resolved against the current directory.

    Raises:
        ConfigError: one line per problem, ``FILE: key.path: expected … (got …)``,
            or a data folder that does not exist.
    """
    path = Path(path)
    tables = load(BenchFitFile, path)
    folder = Path(data_override) if data_override is not None else Path(tables.data.folder)
    if not folder.is_dir():
        raise ConfigError(f"{path}: data folder {folder} does not exist "
                          "(set [data] folder or pass --data DIR)")
    config = BenchFitConfig(path, folder, tables)
    config.fit_settings()  # the solver name and tolerances, checked before any reading
    return config


# --- the fit -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class BenchFit:
    """A fitted servovalve and how well it matches its curves.

    Attributes:
        config: the configuration used.
        files: the bench exports read, by curve name (provenance: path, sha256, units).
        curves: the curves in SI units, by curve name.
        result: the least-squares fit of (K, x_0, k) to all curves together.
        closed_form: the Section 4.4 estimate (eqs. 4.13, 4.14, 4.16), or ``None``.
        closed_form_inputs: the numbers it was computed from (SI).
        closed_form_error: why it does not exist, or ``None``.
        closed_form_rms: rms misfit of the closed-form model by curve [SI], or ``None``.
        misfit: :func:`hydrajax.workflows.fitting.bench.describe_misfit` by curve.
    """

    config: BenchFitConfig
    files: dict[str, BenchCurve]
    curves: dict[str, BenchCurveData]
    result: FitResult
    closed_form: LeakageParameters | None
    closed_form_inputs: dict
    closed_form_error: str | None
    closed_form_rms: dict | None
    misfit: dict

    @property
    def estimates(self) -> LeakageParameters:
        """The fitted (K [m^3/(s Pa^0.5 A)], x_0 [A], k [1])."""
        return LeakageParameters(*[float(v) for v in np.asarray(self.result.estimates)])

    @property
    def supply(self) -> Supply:
        c = self.config.tables.conditions
        return Supply(c.supply_pressure, c.return_pressure)

    def model_curves(self) -> dict[str, dict[str, np.ndarray]]:
        """Per curve, the measured points and the fitted and closed-form model curves
        along increasing current: ``x``, ``y`` (file order), ``x_sorted``, ``fitted``
        and ``closed_form`` (``None`` without a closed-form estimate), SI units."""
        closed = lk.symmetric_model(self.closed_form) if self.closed_form is not None else None
        out = {}
        for name, c in self.curves.items():
            order = np.argsort(c.x)
            out[name] = {
                "kind": c.kind, "x": np.asarray(c.x), "y": np.asarray(c.y),
                "x_sorted": np.asarray(c.x)[order],
                "fitted": np.asarray(c.predict(self.result.model))[order],
                "closed_form": (np.asarray(c.predict(closed))[order]
                                if closed is not None else None)}
        return out

    def sensitivity_curves(self, points: int = 801):
        """(x [A] over ±40 % of the rated current, log-sensitivities of Q_S [m^3/s] and
        P_L [Pa] to K, x_0, k at the estimates; see
        :func:`hydrajax.workflows.fitting.leakage.sensitivities`)."""
        rated = self.config.tables.conditions.rated_current
        x = np.linspace(-0.4 * rated, 0.4 * rated, points)
        c = self.config.tables.conditions
        s = lk.sensitivities(self.estimates, x, c.supply_pressure - c.return_pressure)
        return x, {k: np.asarray(v) for k, v in s.items()}

    def closed_form_dict(self) -> dict:
        cf = self.closed_form
        if cf is None:
            return {"error": self.closed_form_error, "inputs": self.closed_form_inputs}
        return {"K": float(cf.flow_gain), "x0": float(cf.null_opening),
                "k": float(cf.leakage_gain), "rms": self.closed_form_rms,
                "inputs": self.closed_form_inputs}

    def data_dicts(self) -> list[dict]:
        return [{"name": n, "file": f.path, "sha256": f.sha256, "points": int(f.x.size),
                 "x_column": f.x_column, "y_column": f.y_column,
                 "header_units": [f.x_header_unit, f.y_header_unit]}
                for n, f in self.files.items()]

    def as_dict(self) -> dict:
        """Everything as plain numbers: the fit (:meth:`FitResult.as_dict`), ``misfit``,
        ``closed_form``, ``data`` (provenance) and ``config`` (the file)."""
        out = self.result.as_dict()
        out.update({"misfit": self.misfit, "closed_form": self.closed_form_dict(),
                    "data": self.data_dicts(), "config": str(self.config.path)})
        return out


def fit_servovalve_bench(config: BenchFitConfig) -> BenchFit:
    """Read the configured bench curves and fit the symmetric leakage model to them.

    Raises:
        hydrajax.io.DataError: a bench export is missing or unusable.
    """
    tables = config.tables
    files = {n: read_bench_curve(config.folder / c.file, expect_x="current",
                                 expect_y=CURVE_QUANTITY[c.kind])
             for n, c in tables.curves.items()}
    curves = {n: BenchCurveData(c.kind, files[n].x, files[n].y, c.sigma,
                                config.pressure_difference(c), float(c.sign), n)
              for n, c in tables.curves.items()}
    s = tables.start
    start = lk.symmetric_model(LeakageParameters(s.K, s.x0, s.k))
    result = fit(start, lk.symmetric_parameters(), [c.channel() for c in curves.values()],
                 config.fit_settings())
    rated = tables.conditions.rated_current
    by_kind = {c.kind: c for c in curves.values()}
    cf, cf_inputs, cf_error = closed_form_from_curves(by_kind, rated)
    cf_rms = None
    if cf is not None:
        closed = lk.symmetric_model(cf)
        cf_rms = {n: float(np.sqrt(np.mean((np.asarray(c.predict(closed)) - c.y) ** 2)))
                  for n, c in curves.items()}
    misfit = {n: describe_misfit(c, result.model, rated) for n, c in curves.items()}
    return BenchFit(config, files, curves, result, cf, cf_inputs, cf_error, cf_rms, misfit)


# --- the model file --------------------------------------------------------------------------


class LeakyServovalveTable(Strict):
    """The ``[valve]`` table of a servovalve model file: the fields of
    :class:`~hydrajax.components.valves.servo.LeakyServovalve` with the current as
    input x (coefficients [m^3/(s Pa^0.5 A)], null opening [A], leakage gains [1],
    transition pressure [Pa])."""

    supply_coefficients: tuple[float, float]
    return_coefficients: tuple[float, float]
    null_opening: float
    supply_leakage_gains: tuple[float, float]
    return_leakage_gains: tuple[float, float]
    transition_pressure: float = 0.0

    @classmethod
    def of(cls, valve: LeakyServovalve) -> dict:
        """The table's entries for ``valve`` (plain numbers and lists)."""
        return {f: np.asarray(getattr(valve, f), float).tolist() for f in cls.model_fields}

    def build(self) -> LeakyServovalve:
        """The valve (raises :class:`~hydrajax.ParameterError` for out-of-range values)."""
        return LeakyServovalve(*[np.asarray(getattr(self, f), float) for f in VALVE_FIELDS])


#: The fields of :class:`LeakyServovalve` in the order of its constructor (the
#: entries of a model file's ``[valve]`` table).
VALVE_FIELDS = tuple(LeakyServovalveTable.model_fields)


class ModelConditionsTable(Strict):
    """``[conditions]`` of the model file: P_S, P_R [Pa], I_max [A]."""

    supply_pressure: float
    return_pressure: float = 0.0
    rated_current: float | None = None


class ParameterRecord(Strict):
    """One fitted parameter: value and standard error [``unit``]."""

    value: float
    standard_error: float
    unit: str
    identifiable: bool
    at_bound: bool


class DataRecord(Strict):
    """Provenance of one bench export."""

    name: str
    file: str
    sha256: str
    points: int
    x_column: str
    y_column: str
    header_units: tuple[str, str]


class FittedValveFile(Strict):
    """A model file written by ``hydrajax fit`` (format ``hydrajax.fitted_valve.v1``);
    only ``format``, ``[valve]`` and ``[conditions]`` are needed to predict."""

    format: Literal["hydrajax.fitted_valve.v1"]
    model: Literal["LeakyServovalve"] = "LeakyServovalve"
    input_unit: Literal["A"] = "A"
    valve: LeakyServovalveTable
    conditions: ModelConditionsTable
    parameters: dict[str, ParameterRecord] = {}
    fit: dict[str, Any] = {}
    closed_form: dict[str, Any] = {}
    data: list[DataRecord] = []


MODEL_FILE_COMMENT = (
    "Fitted servovalve leakage model (thesis Chapter 4, eqs. 4.4-4.12), written by\n"
    "`hydrajax fit`. All values in SI units; the valve input x is the current [A].")


def model_file_tables(bench: BenchFit) -> dict:
    """The model file's content: the valve, the conditions, the fit with its
    uncertainties and correlation, the closed-form estimate and the data provenance."""
    summary = bench.result.as_dict()
    conditions = bench.config.tables.conditions
    closed = bench.closed_form_dict()
    return {
        "format": FORMAT, "model": "LeakyServovalve", "input_unit": "A",
        "valve": LeakyServovalveTable.of(bench.result.model.valve),
        "conditions": {"supply_pressure": conditions.supply_pressure,
                       "return_pressure": conditions.return_pressure,
                       "rated_current": conditions.rated_current},
        "parameters": summary["parameters"],
        "fit": {k: summary[k] for k in ("converged", "message", "num_steps", "cost",
                                         "reduced_chi2", "num_residuals", "rank")}
        | {"solver": bench.config.tables.fit.solver, "config": str(bench.config.path),
           "unidentifiable": summary["unidentifiable"],
           "parameter_names": list(bench.result.names),
           "correlation": np.nan_to_num(np.asarray(summary["correlation"])).tolist(),
           "rms": summary["channel_rms"]},
        "closed_form": ({k: v for k, v in closed.items() if k not in ("rms", "inputs")}
                        | {"inputs": closed["inputs"]}
                        | ({"rms": closed["rms"]} if closed.get("rms") else {})),
        "data": bench.data_dicts(),
    }


def write_model_file(path, bench: BenchFit) -> Path:
    """Write ``path`` (format ``hydrajax.fitted_valve.v1``); return it."""
    return write_toml(path, model_file_tables(bench), MODEL_FILE_COMMENT)


def read_model_file(path) -> tuple[LeakyServovalve, Supply]:
    """(valve, supply at the test conditions) from a model file written by ``hydrajax fit``.

    Raises:
        ConfigError: not such a file, or a key missing or out of range (file and key named).
    """
    model = load(FittedValveFile, path)
    try:
        valve = model.valve.build()
        supply = Supply(model.conditions.supply_pressure, model.conditions.return_pressure)
    except ParameterError as e:
        raise ConfigError(f"{path}: {e}") from None
    return valve, supply


def predict(model_path, input_path, options: PredictOptions) -> Prediction:
    """The fitted valve at the currents of ``input_path`` (a bench export, or a CSV with
    a current column such as ``I [mA]``; ``options.column`` picks one), at the model's
    supply pressure with the control ports blocked: internal leakage ``Q_S`` [m^3/s]
    (eq. 4.11) and load pressure ``P_L`` [Pa] (eq. 4.12)."""
    options.reject_unused(model_path, "a fitted servovalve model (written by `hydrajax fit`)",
                          uses=("column",))
    valve, supply = read_model_file(model_path)
    header, rows, x = read_quantity_column(input_path, "current", options.column)
    model = ValveTestModel(valve)
    return Prediction(header, rows, {
        "Q_S": (np.asarray(model.internal_leakage(x, supply)), "m^3/s"),
        "P_L": (np.asarray(model.load_pressure(x, supply)), "Pa")})


register_format(ModelFormat(FORMAT, "`hydrajax fit`", predict))
