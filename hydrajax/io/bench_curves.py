"""Reader for X–Y text exported by servovalve test-bench software.

The format (one header row, tab-separated, pairs of X/Y columns per plot):

    Current (mA) - Plot 0<TAB>Flow (GPM) - Plot 0<TAB>Current (mA) - Plot 1<TAB>...
    25.1m<TAB>-2.5<TAB>0<TAB>3<TAB>...
    19m<TAB>171.3m<TAB><TAB>...

* Only the "Plot 0" columns are measurements; the other plots are cursor and
  axis lines of the bench display and are ignored.
* Numbers carry SI prefix letters (``p n u µ m k M G``): ``19.1m`` = 0.0191.
  The prefix is part of the number, so the numbers are in the header's unit
  *without* its own SI prefix: a column headed ``Current (mA)`` holding ``25.1m``
  is 25.1 mA = 0.0251 A. (Pass ``x_unit``/``y_unit`` to override.)
* Empty cells are allowed; rows whose Plot 0 X or Y cell is empty are skipped.
* Units are converted to SI with pint; ``GPM`` is the US gallon per minute.
* Rows keep their file order (a cycled test holds both sweep directions).
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path

import numpy as np

from ..units import registry
from .errors import DataError

PREFIXES = {"p": 1e-12, "n": 1e-9, "u": 1e-6, "µ": 1e-6, "μ": 1e-6, "m": 1e-3, "k": 1e3,
            "M": 1e6, "G": 1e9}
_NUMBER = re.compile(r"^([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)([pnuµμmkMG]?)$")
_HEADER = re.compile(r"^\s*(?P<label>.*?)\s*\((?P<unit>[^)]*)\)\s*-\s*Plot\s*(?P<plot>\d+)\s*$")

#: Header unit spellings that pint does not know, and their pint names.
UNIT_ALIASES = {"GPM": "gallon / minute", "gpm": "gallon / minute", "LPM": "liter / minute",
                "lpm": "liter / minute"}

#: SI units by dimensionality, for the converted columns.
SI_UNITS = {
    "[current]": "A", "[length] ** 3 / [time]": "m^3/s", "[mass] / [length] / [time] ** 2": "Pa",
    "[length]": "m", "[time]": "s", "[electric_potential]": "V",
    "[length] ** 2 * [mass] / [current] / [time] ** 3": "V", "dimensionless": "1",
}

#: Expected dimensionality per quantity name (for ``expect_x``/``expect_y``).
QUANTITIES = {"current": "[current]", "flow": "[length] ** 3 / [time]",
              "pressure": "[mass] / [length] / [time] ** 2", "length": "[length]"}


@dataclasses.dataclass(frozen=True)
class BenchCurve:
    """One measured X–Y curve, in SI units, in file order.

    Attributes:
        path: the file read.
        x_label, y_label: header labels (e.g. ``"Current"``, ``"Flow"``).
        x_header_unit, y_header_unit: units as written in the header.
        x_unit, y_unit: SI units of ``x`` and ``y`` (``"A"``, ``"m^3/s"``, ``"Pa"``).
        x, y: the data [x_unit], [y_unit], shape (n,).
        rows: 1-based file line of each point (the header is line 1).
        skipped_rows: data rows without a Plot 0 X or Y value.
        sha256: digest of the file bytes (data provenance).
    """

    path: str
    x_label: str
    y_label: str
    x_header_unit: str
    y_header_unit: str
    x_unit: str
    y_unit: str
    x: np.ndarray
    y: np.ndarray
    rows: np.ndarray
    skipped_rows: int
    sha256: str

    @property
    def x_column(self) -> str:
        """Column name with the SI unit, e.g. ``"Current [A]"``."""
        return f"{self.x_label} [{self.x_unit}]"

    @property
    def y_column(self) -> str:
        return f"{self.y_label} [{self.y_unit}]"


def parse_number(cell: str) -> float:
    """``'19.1m'`` -> 0.0191; ``'-3k'`` -> -3000.0. Raises ValueError."""
    m = _NUMBER.match(cell.strip())
    if not m:
        raise ValueError(f"cannot read {cell!r} as a number (optionally with an SI prefix "
                         f"letter {''.join(PREFIXES)})")
    return float(m.group(1)) * PREFIXES.get(m.group(2), 1.0)


def _unit_factor(path, column, header_unit, override, expect):
    """(factor to SI, SI unit name) for a column's numbers."""
    ureg = registry()
    where = f"{path}, column {column!r}"
    if override is not None:
        spelled = UNIT_ALIASES.get(override, override)
    else:
        spelled = UNIT_ALIASES.get(header_unit.strip(), header_unit.strip())
        # the numbers carry their own prefix: drop the header unit's SI prefix
        try:
            parsed = ureg.parse_unit_name(spelled)
        except Exception:
            parsed = ()
        if len(parsed) == 1 and parsed[0][0]:
            spelled = parsed[0][1]
    try:
        q = ureg.Quantity(1.0, spelled)
    except Exception:
        raise DataError(f"{where}: unknown unit {header_unit!r}") from None
    dim = str(q.dimensionality) if not q.dimensionless else "dimensionless"
    if expect is not None:
        want = QUANTITIES.get(expect, expect)
        if dim != want:
            raise DataError(f"{where}: unit {header_unit!r} is of dimension {dim}; "
                                   f"expected a {expect} ({want})")
    si = SI_UNITS.get(dim)
    if si is None:
        base = q.to_base_units()
        return float(base.magnitude), f"{base.units:~}"
    target = "dimensionless" if si == "1" else si.replace("^", "**")
    return float(q.to(target).magnitude), si


def read_bench_curve(path, *, x_unit: str | None = None, y_unit: str | None = None,
                     expect_x: str | None = None, expect_y: str | None = None) -> BenchCurve:
    """Read the Plot 0 curve of a bench text file.

    Args:
        path: the file.
        x_unit, y_unit: units of the numbers (overriding the header, e.g. ``"A"``).
        expect_x, expect_y: required quantity (``"current"``, ``"flow"``,
            ``"pressure"``, ``"length"``) or a pint dimensionality string; a header
            unit of another dimension is an error.

    Raises:
        DataError: empty file, no Plot 0 columns, unknown or mismatched
            units, unreadable numbers, no data rows.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise DataError(f"{path}: cannot read the file ({e.strerror})") from None
    text = raw.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if not lines or not any(line.strip() for line in lines):
        raise DataError(f"{path}: the file is empty; expected a header row such as "
                               "'Current (mA) - Plot 0<TAB>Flow (GPM) - Plot 0' and data rows")
    header = lines[0].rstrip("\r\n").split("\t")
    plot0 = []
    for i, name in enumerate(header):
        m = _HEADER.match(name)
        if m and m.group("plot") == "0":
            plot0.append((i, name.strip(), m.group("label"), m.group("unit")))
    if len(plot0) < 2:
        found = [h for h in header if h.strip()]
        raise DataError(f"{path}: no 'Plot 0' data columns (need an X and a Y column "
                               f"named like 'Current (mA) - Plot 0'); header has {found}")
    (ix, nx, lx, ux), (iy, ny, ly, uy) = plot0[:2]
    fx, sx = _unit_factor(path, nx, ux, x_unit, expect_x)
    fy, sy = _unit_factor(path, ny, uy, y_unit, expect_y)
    xs, ys, rows = [], [], []
    skipped = 0
    for lineno, line in enumerate(lines[1:], start=2):
        cells = line.rstrip("\r\n").split("\t")
        cx = cells[ix].strip() if ix < len(cells) else ""
        cy = cells[iy].strip() if iy < len(cells) else ""
        if not cx or not cy:
            skipped += 1
            continue
        for cell, col in ((cx, nx), (cy, ny)):
            try:
                parse_number(cell)
            except ValueError as e:
                raise DataError(f"{path}, line {lineno}, column {col!r}: {e}") from None
        xs.append(parse_number(cx))
        ys.append(parse_number(cy))
        rows.append(lineno)
    if not xs:
        raise DataError(f"{path}: the 'Plot 0' columns {nx!r}, {ny!r} hold no data rows")
    return BenchCurve(str(path), lx, ly, ux, uy, sx, sy, np.asarray(xs) * fx,
                      np.asarray(ys) * fy, np.asarray(rows), skipped,
                      hashlib.sha256(raw).hexdigest())


def is_bench_file(path) -> bool:
    """True when the first line looks like a bench header (has a 'Plot 0' column)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            first = f.readline()
    except OSError:
        return False
    return any(_HEADER.match(c) and _HEADER.match(c).group("plot") == "0"
               for c in first.rstrip("\r\n").split("\t"))
