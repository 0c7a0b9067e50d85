"""Model files (``model.toml``) and ``hydrajax predict``: one dispatch on the file's
``format`` key.

Each workflow that writes a model file owns its format: it writes and reads the
file and registers a :class:`ModelFormat` under the format name in
:data:`FORMATS`. ``hydrajax predict`` reads only the ``format`` key and hands the
file to the registered entry, which returns a :class:`Prediction`; the face
writes it with :func:`hydrajax.io.tables.write_prediction`.

Every prediction follows one convention: the input file's columns are kept as
they are, in file order, and each predicted quantity is added as a new column
named ``<quantity>_predicted [<SI unit>]``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._registry import Registry
from .schema import ConfigError, read_toml


@dataclasses.dataclass(frozen=True)
class PredictOptions:
    """Options of ``hydrajax predict`` (each format says which apply to it).

    Attributes:
        column: the input column holding the model's input (``None``: the format's rule).
        initial_state: ``"data"`` (from the input's first rows) or ``"model"`` (the
            state stored in the model file).
        rate: sample rate [Hz] of an input without a time column, or ``None``.
    """

    column: str | None = None
    initial_state: str = "data"
    rate: float | None = None

    def reject_unused(self, path, model: str, *, uses: tuple[str, ...] = ()) -> None:
        """:class:`ConfigError` naming the model file at ``path`` and every option given
        that ``model`` (what the file holds, in words) does not use; ``uses`` names the
        attributes that apply (``initial_state = "data"`` counts as not given)."""
        given = {"column": (self.column is not None, f"--column {self.column!r}"),
                 "initial_state": (self.initial_state != "data",
                                   f"--initial-state {self.initial_state}"),
                 "rate": (self.rate is not None, f"--rate {self.rate}")}
        unused = [flag for name, (on, flag) in given.items() if on and name not in uses]
        if unused:
            raise ConfigError(f"{path}: {' and '.join(unused)} does not apply to {model}")


@dataclasses.dataclass(frozen=True)
class Prediction:
    """A model evaluated on an input file.

    Attributes:
        header: the input's column names, as in the file.
        rows: the input's data rows (cells as text), in file order.
        predicted: ``{quantity: (values, SI unit)}``, one value per row; written as
            ``<quantity>_predicted [<unit>]``.
        status: one line on how the prediction went (e.g. the solver status by name).
    """

    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    predicted: dict[str, tuple[np.ndarray, str]]
    status: str = ""


@dataclasses.dataclass(frozen=True)
class ModelFormat:
    """A registered model-file format.

    Attributes:
        name: the value of the file's ``format`` key.
        written_by: the command that writes it (for messages).
        predict: ``(model file, input file, options) -> Prediction``; raises
            :class:`ConfigError` for a bad model file or an option that does not
            apply, :class:`hydrajax.io.errors.DataError` for a bad input.
    """

    name: str
    written_by: str
    predict: Callable[[Path, Path, PredictOptions], Prediction]


#: The model-file formats by ``format`` key.
FORMATS: Registry[ModelFormat] = Registry("model-file format")


def register_format(fmt: ModelFormat) -> ModelFormat:
    return FORMATS.add(fmt.name, fmt)


def format_of(path) -> ModelFormat:
    """The registered format of the model file at ``path`` (its ``format`` key)."""
    raw = read_toml(path)
    name = raw.get("format")
    if name not in FORMATS:
        known = ", ".join(f"{n!r} ({FORMATS[n].written_by})" for n in FORMATS)
        raise ConfigError(f"{path}: format: expected one of {known} (got {name!r})")
    return FORMATS[name]
