"""Reading sampled actuator records: a CSV with columns ``k`` (sample index), ``u`` (input) and ``p`` (output).

The header row names the columns (any order, extra columns are kept but not
used). Numbers are plain decimals or numpy's ``repr`` form ``np.float64(1.5)``.
``k`` must be strictly increasing; the model's time unit is one step of ``k``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
from pathlib import Path

import numpy as np

from ...io.cells import finite_number
from ...io.errors import DataError

#: Fewest rows a record may have (the input spline needs three knots).
MIN_ROWS = 3


@dataclasses.dataclass(frozen=True)
class ActuatorRecord:
    """A sampled record, rows in file order.

    Attributes:
        path: the file read.
        sha256: hex digest of its bytes (provenance).
        header: column names as in the file.
        rows: the cells of every data row, as text (kept for the output of ``predict``).
        k: sample index [samples], strictly increasing, (n,).
        u: input [input unit], (n,).
        p: output [output unit], (n,), or ``None`` when not read.
    """

    path: str
    sha256: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    k: np.ndarray
    u: np.ndarray
    p: np.ndarray | None

    @property
    def times(self) -> np.ndarray:
        """τ = k − k[0] [samples]: the model's time axis (rest at the first row)."""
        return self.k - self.k[0]

    def __len__(self):
        return self.k.shape[0]


def read_actuator_record(path, *, require_output: bool = True) -> ActuatorRecord:
    """Read a record; ``require_output=False`` reads only ``k`` and ``u`` (``p`` is ``None``).

    Raises:
        DataError: missing file or column, unreadable or non-finite number,
            non-increasing ``k``, fewer than :data:`MIN_ROWS` rows.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise DataError(f"{path}: is a folder; expected a CSV file with columns k, u, p") \
            from None
    table = list(csv.reader(raw.decode("utf-8-sig").splitlines()))
    if not table or not any(c.strip() for c in table[0]):
        raise DataError(f"{path}: the file is empty; expected a header row 'k,u,p'")
    header = tuple(c.strip() for c in table[0])
    needed = ("k", "u", "p") if require_output else ("k", "u")
    missing = [c for c in needed if c not in header]
    if missing:
        raise DataError(f"{path}: missing column(s) {missing} in the header {list(header)}; "
                          f"expected columns {list(needed)}")
    body = [(i, r) for i, r in enumerate(table[1:], start=2) if any(c.strip() for c in r)]
    if len(body) < MIN_ROWS:
        raise DataError(f"{path}: {len(body)} data row(s); at least {MIN_ROWS} are needed")
    cols = {c: header.index(c) for c in needed}
    values = {c: np.empty(len(body)) for c in cols}
    for j, (line, row) in enumerate(body):
        for c, i in cols.items():
            if i >= len(row) or not row[i].strip():
                raise DataError(f"{path}, line {line}, column {c!r}: the cell is empty")
            values[c][j] = finite_number(row[i], path, line, c, DataError)
    k = values["k"]
    bad = np.flatnonzero(np.diff(k) <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        raise DataError(f"{path}, line {body[j][0]}, column 'k': k = {k[j]:g} after "
                          f"k = {k[j - 1]:g}; k must be strictly increasing")
    return ActuatorRecord(str(path), hashlib.sha256(raw).hexdigest(), header,
                          tuple(tuple(r) for _, r in body), k, values["u"], values.get("p"))
