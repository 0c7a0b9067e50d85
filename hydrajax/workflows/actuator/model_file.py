"""The fitted actuator model file (format ``hydrajax.fitted_actuator.v1``) and its
evaluation on new inputs.

The file holds every field of the augmented
:class:`~hydrajax.systems.actuator_benchmark.ActuatorBenchmarkSystem` (scaled
units, time in samples), the RK4 substeps, the effects added, the standard
errors, the windows, the free-simulation errors and the data provenance.
:func:`predict` simulates it from rest at the first row of an input CSV with
columns ``k`` and ``u``; it is registered with
:func:`hydrajax.io.model_files.register_format`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
import pydantic

from ..._checks import ParameterError
from ...io.errors import DataError
from ...io.model_files import ModelFormat, PredictOptions, Prediction, register_format
from ...io.schema import ConfigError, Strict, load, write_toml
from ...systems.actuator_benchmark import ActuatorBenchmarkSystem
from .config import ActuatorFit, require_known
from .data import read_actuator_record
from .model import BASELINE_FIELDS, build_system, parameter_values, simulate_output

FORMAT = "hydrajax.fitted_actuator.v1"

#: Unit of the predicted output p (the record's own scaled unit).
OUTPUT_UNIT = "output unit"

MODEL_FILE_COMMENT = (
    "Fitted grey-box actuator model (valve + chamber + load, scaled units, time in\n"
    "samples), written by `hydrajax fit`. See ActuatorBenchmarkSystem.")


class FittedActuatorFile(Strict):
    """A model file written by ``hydrajax fit`` for ``kind = "actuator"``; only
    ``format``, ``substeps`` and ``[parameters]`` are needed to predict.

    Attributes:
        substeps: RK4 steps per sample (>= 1).
        parameters: field values of the system [the units of
            ``ActuatorBenchmarkSystem.units``]; at least the baseline's.
    """

    format: Literal["hydrajax.fitted_actuator.v1"]
    model: Literal["ActuatorBenchmarkSystem"] = "ActuatorBenchmarkSystem"
    substeps: pydantic.StrictInt = pydantic.Field(ge=1)
    effects: list[str] = []
    parameters: dict[str, float]
    uncertainty: dict[str, dict[str, Any]] = {}
    fit: dict[str, Any] = {}
    rms: dict[str, dict[str, float]] = {}
    data: dict[str, Any] = {}

    @pydantic.field_validator("parameters")
    @classmethod
    def _baseline_present(cls, values):
        missing = [f for f in BASELINE_FIELDS if f not in values]
        if missing:
            raise ValueError(f"expected every baseline field {list(BASELINE_FIELDS)} "
                             f"(got no {missing})")
        return require_known(values, ActuatorBenchmarkSystem.units,
                             "fields of ActuatorBenchmarkSystem")


def model_file_tables(fit: ActuatorFit) -> dict:
    """The model file's content for a configured study."""
    study, record, settings = fit.study, fit.record, fit.config.settings
    summary = study.final.as_dict()
    return {
        "format": FORMAT, "model": "ActuatorBenchmarkSystem",
        "substeps": settings.substeps, "effects": list(study.effects),
        "parameters": parameter_values(study.final.model),
        "uncertainty": summary["parameters"],
        "fit": {"converged": summary["converged"], "message": summary["message"],
                "num_steps": summary["num_steps"], "unidentifiable": summary["unidentifiable"],
                "config": str(fit.config.path),
                "windows": [0, settings.selection_samples, settings.fit_samples, len(record)]},
        "rms": {"fit": study.rms["fit"], "test": study.rms["test"]},
        "data": {"file": record.path, "sha256": record.sha256, "rows": len(record)},
    }


def write_model_file(path, fit: ActuatorFit) -> Path:
    """Write ``path`` (format ``hydrajax.fitted_actuator.v1``); return it."""
    return write_toml(path, model_file_tables(fit), MODEL_FILE_COMMENT)


def read_model_file(path) -> tuple[dict[str, float], int]:
    """(field values, RK4 substeps per sample) from a model file written by ``hydrajax fit``.

    Raises:
        ConfigError: not such a file, or a key missing or of the wrong type.
    """
    model = load(FittedActuatorFile, path)
    return dict(model.parameters), model.substeps


def predict(model_path, input_path, options: PredictOptions) -> Prediction:
    """The model simulated from rest at the first row of ``input_path`` (a CSV with
    columns ``k`` and ``u``, time in steps of ``k``): the output ``p`` [output unit].

    Raises:
        ConfigError: a bad model file, or an option that does not apply.
        hydrajax.io.DataError: a bad input, or a simulation that became non-finite.
    """
    options.reject_unused(model_path, "a fitted actuator model (written by `hydrajax fit`; "
                          "input columns k and u, simulated from rest)")
    values, substeps = read_model_file(model_path)
    record = read_actuator_record(input_path, require_output=False)
    try:
        system = build_system(record.u, record.times, values)
    except ParameterError as e:
        raise ConfigError(f"{model_path}: parameters: {e}") from None
    p = simulate_output(system, record.times, substeps)
    bad = np.flatnonzero(~np.isfinite(p))
    if bad.size:
        raise DataError(f"{input_path}: the simulation of this input became non-finite at "
                        f"k = {record.k[bad[0]]:g} (row {int(bad[0]) + 1})")
    return Prediction(record.header, record.rows, {"p": (p, OUTPUT_UNIT)})


register_format(ModelFormat(FORMAT, "`hydrajax fit` (kind = \"actuator\")", predict))
