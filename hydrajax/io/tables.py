"""Input tables of ``hydrajax predict`` and the prediction CSV it writes.

An input table is a CSV file with a header row, or a test-bench export
(:mod:`.bench_curves`). A column is found by a unit in its header,
``I [mA]`` or ``Current (A)``, converted to SI with pint.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np

from ..units import registry
from .bench_curves import is_bench_file, read_bench_curve
from .errors import DataError
from .model_files import Prediction

_CSV_UNIT = re.compile(r"^\s*(?P<label>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")

#: Quantities a column can be looked up by: pint dimensionality and SI unit.
DIMENSIONS = {"current": ("[current]", "A")}


def read_csv_table(path) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """(header, non-empty data rows) of a CSV file, cells as text."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            table = list(csv.reader(f))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder; expected a CSV file") from None
    if not table or not any(cell.strip() for cell in table[0]):
        raise DataError(f"{path}: the file is empty; expected a header row")
    header = tuple(h.strip() for h in table[0])
    rows = tuple(tuple(r) for r in table[1:] if any(cell.strip() for cell in r))
    return header, rows


def read_quantity_column(path, quantity: str = "current", column: str | None = None):
    """(header, rows, values [SI]) of the column of ``quantity`` in an input table.

    A bench export gives its Plot 0 curve (the X column is the one read). In a
    CSV, ``column`` names the column; otherwise the first column whose header
    unit has the quantity's dimension is used."""
    dim, si = DIMENSIONS[quantity]
    path = Path(path)
    if is_bench_file(path):
        c = read_bench_curve(path, expect_x=quantity)
        rows = tuple((repr(float(a)), repr(float(b))) for a, b in zip(c.x, c.y))
        return (c.x_column, c.y_column), rows, c.x
    header, rows = read_csv_table(path)
    ureg = registry()
    chosen = None
    for i, name in enumerate(header):
        if column is not None and name != column:
            continue
        m = _CSV_UNIT.match(name)
        if not m:
            if column is not None:
                raise DataError(f"{path}, column {name!r}: no unit in the header "
                                f"(expected e.g. 'I [{si}]')")
            continue
        try:
            q = ureg.Quantity(1.0, m.group("unit"))
        except Exception:  # pint raises several unrelated types for bad strings
            raise DataError(f"{path}, column {name!r}: unknown unit {m.group('unit')!r}") from None
        if str(q.dimensionality) != dim:
            if column is not None:
                raise DataError(f"{path}, column {name!r}: unit {m.group('unit')!r} is not a "
                                f"{quantity} (expected a unit convertible to {si})")
            continue
        chosen = (i, float(q.to(si).magnitude))
        break
    if chosen is None:
        what = f"column {column!r}" if column else f"column whose unit is a {quantity}"
        raise DataError(f"{path}: no {what} in the header {list(header)}")
    i, scale = chosen
    values = []
    for line, r in enumerate(rows, start=2):
        try:
            values.append(float(r[i]) * scale)
        except (ValueError, IndexError):
            raise DataError(f"{path}, line {line}, column {header[i]!r}: cannot read "
                            f"{r[i] if i < len(r) else ''!r} as a number") from None
    return header, rows, np.asarray(values)


def prediction_column(quantity: str, unit: str) -> str:
    """The output column name of a predicted quantity: ``x_p_predicted [m]``."""
    return f"{quantity}_predicted [{unit}]"


def write_prediction(path, prediction: Prediction) -> Path:
    """CSV of the input rows as read, in file order (short rows padded), plus one
    column per predicted quantity (:func:`prediction_column`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = list(prediction.header)
    names = [prediction_column(q, u) for q, (_, u) in prediction.predicted.items()]
    clash = sorted(set(names) & set(header))
    if clash:
        raise DataError(f"{path}: the input already has column(s) {clash}; rename them")
    values = [np.asarray(v) for v, _ in prediction.predicted.values()]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header + names)
        for i, r in enumerate(prediction.rows):
            w.writerow(list(r) + [""] * (len(header) - len(r))
                       + [repr(float(v[i])) for v in values])
    return path
