"""The actuator fit configuration (``kind = "actuator"``, e.g. ``sweeps/fit_actuator.toml``)
and the configured fit of a record.

* :class:`ActuatorFitFile`, :func:`load_config` — the file's tables, checked, as
  :class:`ActuatorFitConfig` (the record to read and the
  :class:`~hydrajax.workflows.actuator.study.ActuatorStudySettings`);
* :func:`fit_record` — reads the record and runs the study on it
  (:class:`ActuatorFit`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Literal

import pydantic
from pydantic import StrictFloat, StrictInt

from ..._checks import ParameterError
from ...io.schema import ConfigError, Strict, load
from ..fitting import FitSettings
from .data import ActuatorRecord, read_actuator_record
from .model import DEFAULT_CANDIDATES, EFFECTS
from .study import ActuatorStudy, ActuatorStudySettings, run_study

#: The value of the configuration's ``kind`` key.
KIND = "actuator"

#: Record read when the configuration names none (relative to the current directory).
DEFAULT_DATA = "../shared/data/hydraulic_actuator/actuator_train.csv"

#: Fewest rows of the selection window (the baseline fit and the score tests).
MIN_SELECTION_SAMPLES = 10


def require_known(names, known, what: str):
    """``names``, or a ValueError (a schema error) listing those not in ``known``."""
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"expected {what} from {list(known)} (got unknown {unknown})")
    return names


class DataTable(Strict):
    """``[data]``: the record ``file`` (columns k, u, p; ``--data FILE`` overrides it)."""

    file: str = DEFAULT_DATA


class WindowsTable(Strict):
    """``[windows]``, sample counts from the first row.

    Attributes:
        fit_samples: rows [0, fit_samples) are used for fitting and every choice;
            the rest is the test window.
        selection_samples: rows [0, selection_samples) for the baseline fit, score
            tests and refits; [selection_samples, fit_samples) confirms.
    """

    fit_samples: StrictInt = 384
    selection_samples: StrictInt = 288

    @pydantic.field_validator("selection_samples")
    @classmethod
    def _inside_the_fit_window(cls, value, info):
        n_fit = info.data.get("fit_samples")
        if n_fit is not None and not MIN_SELECTION_SAMPLES < value < n_fit:
            raise ValueError(f"expected {MIN_SELECTION_SAMPLES} < selection_samples < "
                             f"fit_samples = {n_fit} (got {value})")
        return value


class SimulationTable(Strict):
    """``[simulation]``: ``substeps``, RK4 steps per sample (>= 1)."""

    substeps: StrictInt = pydantic.Field(2, ge=1)


class SearchTable(Strict):
    """``[search]`` of the effect search.

    Attributes:
        max_effects: most effects added, one per round (>= 0).
        bic_threshold: a candidate must lower the BIC by more than this [1] (> 0).
        candidates: names of the effects tried (any of
            :data:`~hydrajax.workflows.actuator.model.EFFECTS`; default
            :data:`~hydrajax.workflows.actuator.model.DEFAULT_CANDIDATES`).
    """

    max_effects: StrictInt = pydantic.Field(3, ge=0)
    bic_threshold: StrictFloat = pydantic.Field(2.0, gt=0)
    candidates: tuple[str, ...] = DEFAULT_CANDIDATES

    @pydantic.field_validator("candidates")
    @classmethod
    def _known_effects(cls, names):
        return require_known(names, EFFECTS, "effect names")


class FitTable(Strict):
    """``[fit]``: solver and tolerances (no defaults for the tolerances)."""

    solver: str = "levenberg_marquardt"
    rtol: StrictFloat
    atol: StrictFloat
    max_steps: StrictInt


class ActuatorFitFile(Strict):
    """An actuator fit configuration."""

    kind: Literal["actuator"]
    data: DataTable = DataTable()
    windows: WindowsTable = WindowsTable()
    simulation: SimulationTable = SimulationTable()
    search: SearchTable = SearchTable()
    fit: FitTable


@dataclasses.dataclass(frozen=True)
class ActuatorFitConfig:
    """A loaded actuator fit configuration.

    Attributes:
        path: the configuration file.
        data: the record to fit (``[data] file`` or its override).
        settings: the study settings.
    """

    path: Path
    data: Path
    settings: ActuatorStudySettings


def is_actuator_config(raw: dict) -> bool:
    """Whether the parsed configuration ``raw`` is an actuator fit (``kind = "actuator"``)."""
    return raw.get("kind") == KIND


def load_config(path, data_override=None) -> ActuatorFitConfig:
    """The checked configuration at ``path``; ``data_override`` replaces ``[data] file``.

    Raises:
        ConfigError: one line per problem, ``FILE: key.path: expected … (got …)``.
    """
    path = Path(path)
    tables = load(ActuatorFitFile, path)
    data = Path(data_override) if data_override is not None else Path(tables.data.file)
    w, s, f = tables.windows, tables.search, tables.fit
    try:
        fit = FitSettings(f.rtol, f.atol, f.max_steps, solver=f.solver)
        settings = ActuatorStudySettings(w.fit_samples, w.selection_samples,
                                         tables.simulation.substeps, fit,
                                         max_effects=s.max_effects,
                                         bic_threshold=s.bic_threshold,
                                         candidates=tuple(s.candidates))
    except ParameterError as e:
        raise ConfigError(f"{path}: {e}") from None
    return ActuatorFitConfig(path, data, settings)


@dataclasses.dataclass(frozen=True)
class ActuatorFit:
    """A configured study of one record.

    Attributes:
        config: the configuration used.
        record: the record read.
        study: what the study found.
    """

    config: ActuatorFitConfig
    record: ActuatorRecord
    study: ActuatorStudy

    def as_dict(self) -> dict:
        """The study (:meth:`ActuatorStudy.as_dict`) and the record's provenance (``data``)."""
        return self.study.as_dict() | {"data": {"file": self.record.path,
                                                "sha256": self.record.sha256,
                                                "rows": len(self.record)}}


def fit_record(config: ActuatorFitConfig, *,
               progress: Callable[[str], None] | None = None) -> ActuatorFit:
    """Read the configured record and run the study on it.

    Raises:
        hydrajax.io.DataError: the record is missing or unusable.
        ConfigError: the record has no rows after the fit window.
    """
    record = read_actuator_record(config.data)
    n_fit = config.settings.fit_samples
    if len(record) <= n_fit:
        raise ConfigError(f"{config.path}: windows.fit_samples: expected fewer than the "
                          f"{len(record)} rows of {config.data}, to leave a test window "
                          f"(got {n_fit})")
    return ActuatorFit(config, record, run_study(record, config.settings, progress=progress))
