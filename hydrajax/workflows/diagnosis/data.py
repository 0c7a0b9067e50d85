"""Reading and checking diagnosis inputs: time-series CSV files (data, refused with
:class:`~hydrajax.io.errors.DataError`) and rig TOML files (configuration, refused
with :class:`~hydrajax.io.schema.ConfigError`).

Every refusal names the file, the column or key path, and the problem.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import AfterValidator, StrictStr, model_validator

from ...io.cells import finite_number
from ...io.errors import DataError
from ...io.schema import Quantity, Strict, load
from .rig import DEFAULT_FIT, FRICTION_VELOCITY, LEAKAGE_GAIN, RIG_PARAMETERS, Rig
from .records import TimeSeries

REQUIRED_COLUMNS = ("t", "xv", "xp", "P1", "P2")
#: Fewer rows than this cannot support a baseline calibration plus candidates.
MIN_SAMPLES = 50
#: A measured position may lie this fraction of the stroke beyond an end stop (sensor
#: noise and offset); farther out it is a glitch or a unit error.
STROKE_MARGIN = 0.05
#: No chamber pressure lies below vacuum: 0 Pa absolute, i.e. −1 atm if the record is gauge.
PRESSURE_FLOOR = -101325.0
#: A chamber pressure above this multiple of P_S is refused (intensification by a
#: load can exceed P_S, but not by this much in a valve-controlled cylinder).
PRESSURE_CEILING_FACTOR = 2.0


def read_time_series(path, rig: Rig | None = None, *, drop_bad_rows: bool = False) -> TimeSeries:
    """Read ``t, xv, xp, P1, P2`` (SI) from a CSV with a header row; extra columns are ignored.

    Refused: missing columns, unreadable or non-finite numbers, time not strictly
    increasing (non-monotone or duplicated), fewer than ``MIN_SAMPLES`` rows. Given the
    ``rig``, also values no rig can produce — a position beyond its stroke
    (|xp| > S/2 + :data:`STROKE_MARGIN` S), a pressure below vacuum
    (:data:`PRESSURE_FLOOR`) or above :data:`PRESSURE_CEILING_FACTOR` P_S — naming the
    first such row and how many there are, and pressures that look like bar (all
    |P| < 1000 while P_S > 1e5 Pa).

    ``drop_bad_rows``: rows with an empty or non-finite (NaN, inf) cell in a required
    column — a logger's dropouts — are skipped instead of refused; their file lines
    are in ``TimeSeries.dropped_lines``. Unreadable text is refused either way."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            table = [(line, r) for line, r in enumerate(csv.reader(f), start=1)
                     if any(c.strip() for c in r) or len(r) > 1]  # ",,,," is a dropout row
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    if not table:
        raise DataError(f"{path}: empty file; expected a header row with columns "
                        f"{list(REQUIRED_COLUMNS)}")
    header = [h.strip() for h in table[0][1]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise DataError(f"{path}: missing column(s) {missing}; the header is {header}, expected "
                        f"at least {list(REQUIRED_COLUMNS)} (t [s], xv [m], xp [m], P1 [Pa], P2 [Pa])")
    index = [header.index(c) for c in REQUIRED_COLUMNS]
    values, lines, dropped = [], [], []
    for line, row in table[1:]:
        cells = [row[i].strip() if i < len(row) else "" for i in index]
        if drop_bad_rows and any(_is_dropout(cell) for cell in cells):
            dropped.append(line)
            continue
        values.append([finite_number(cell, path, line, c, DataError)
                       for cell, c in zip(cells, REQUIRED_COLUMNS)])
        lines.append(line)
    cols = dict(zip(REQUIRED_COLUMNS, np.asarray(values, float).reshape(-1, 5).T))
    lines = np.asarray(lines, int)
    n = lines.size
    if n < MIN_SAMPLES:
        kept = f" after dropping {len(dropped)} bad rows" if dropped else ""
        raise DataError(f"{path}: only {n} data rows{kept}; at least {MIN_SAMPLES} are needed to "
                        "calibrate the baseline and test candidates")
    dt = np.diff(cols["t"])
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        what = "duplicated" if dt[k] == 0 else "decreasing (non-monotone)"
        raise DataError(f"{path}, line {lines[k + 1]}, column 't': time {float(cols['t'][k + 1])!r} "
                        f"is {what} after {float(cols['t'][k])!r}; t must be strictly increasing")
    if rig is not None:
        _check_physical_range(path, cols, lines, rig)
    return TimeSeries(cols["t"], cols["xv"], cols["xp"], cols["P1"], cols["P2"],
                      source=str(path), dropped_lines=tuple(dropped))


def _is_dropout(cell: str) -> bool:
    """An empty cell, or one that reads as NaN or infinite."""
    if not cell:
        return True
    try:
        return not np.isfinite(float(cell))
    except ValueError:
        return False


def _check_physical_range(path, cols, lines, rig: Rig) -> None:
    """Refuse values the rig cannot produce (see :func:`read_time_series`)."""
    if rig.PS > 1e5:
        for c in ("P1", "P2"):
            if np.max(np.abs(cols[c])) < 1000.0:
                raise DataError(f"{path}, column {c!r}: all |{c}| < 1000 while P_S = "
                                f"{rig.PS:.4g} Pa; the pressures look like bar — give them in Pa")
    reach = rig.stroke / 2 + STROKE_MARGIN * rig.stroke
    ceiling = PRESSURE_CEILING_FACTOR * rig.PS
    ranges = {"xp": (-reach, reach, f"|xp| <= S/2 + {STROKE_MARGIN:g} S = {reach:.4g} m "
                                    f"(stroke S = {rig.stroke:.4g} m)", "m")}
    for c in ("P1", "P2"):
        ranges[c] = (PRESSURE_FLOOR, ceiling, f"{PRESSURE_FLOOR:.6g} Pa (vacuum) <= {c} <= "
                                              f"{PRESSURE_CEILING_FACTOR:g} P_S = {ceiling:.4g} Pa", "Pa")
    for c, (low, high, expected, unit) in ranges.items():
        bad = np.flatnonzero((cols[c] < low) | (cols[c] > high))
        if bad.size:
            k = int(bad[0])
            more = f" ({bad.size} rows in all)" if bad.size > 1 else ""
            raise DataError(f"{path}, line {lines[k]}, column {c!r}: {float(cols[c][k])!r} {unit} "
                            f"is outside what the rig can produce, expected {expected}{more}; "
                            "a glitch or a unit error — correct or remove the row")


def _known_fit_names(names: tuple[str, ...]) -> tuple[str, ...]:
    for n in names:
        if n not in RIG_PARAMETERS:
            raise ValueError(f"unknown parameter {n!r}; expected some of "
                             f"{sorted(RIG_PARAMETERS)}")
    return names


#: Rig-file names of the parameters a baseline calibration moves.
FitNames = Annotated[tuple[StrictStr, ...], AfterValidator(_known_fit_names)]


class SupplyTable(Strict):
    """``[supply]``: supply and return pressure."""

    PS: Quantity("Pa", gt=0)
    PR: Quantity("Pa", ge=0) = 0.0

    @model_validator(mode="after")
    def _return_below_supply(self):
        if not self.PR < self.PS:
            raise ValueError(f"PR = {self.PR:g} Pa must be < PS = {self.PS:g} Pa")
        return self


class ValveTable(Strict):
    """``[valve]``: flow coefficient α and spool stroke L."""

    alpha: Quantity("m^2/(s Pa^0.5)", gt=0)
    L: Quantity("m", gt=0)


class CylinderTable(Strict):
    """``[cylinder]``: areas, chamber volumes at mid-stroke, stroke, bulk modulus."""

    A1: Quantity("m^2", gt=0)
    A2: Quantity("m^2", gt=0)
    V10: Quantity("m^3", gt=0)
    V20: Quantity("m^3", gt=0)
    stroke: Quantity("m", gt=0)
    beta: Quantity("Pa", gt=0)


class LoadTable(Strict):
    """``[load]``: mass, damping and stiffness."""

    m: Quantity("kg", gt=0)
    b: Quantity("N s/m", ge=0) = 0.0
    k: Quantity("N/m", ge=0) = 0.0


class FitTable(Strict):
    """``[fit]``: the parameters the baseline calibration moves."""

    parameters: FitNames = DEFAULT_FIT


class OptionsTable(Strict):
    """``[options]``: v_s of the smoothed Coulomb law and the start of the leakage gain k."""

    friction_velocity: Quantity("m/s", gt=0) = FRICTION_VELOCITY
    leakage_gain: Quantity("1", ge=0) = LEAKAGE_GAIN


class RigFile(Strict):
    """A rig file: tables supply, valve, cylinder, load; optional fit and options.
    Quantities are SI numbers or strings with units (``PS = "100 bar"``)."""

    supply: SupplyTable
    valve: ValveTable
    cylinder: CylinderTable
    load: LoadTable
    fit: FitTable = FitTable()
    options: OptionsTable = OptionsTable()

    def rig(self) -> Rig:
        return Rig(**self.supply.model_dump(), **self.valve.model_dump(),
                   **self.cylinder.model_dump(), **self.load.model_dump(),
                   fit=self.fit.parameters, **self.options.model_dump())


def read_rig(path) -> Rig:
    """The :class:`Rig` of a rig file (:class:`RigFile`); a problem raises
    :class:`~hydrajax.io.schema.ConfigError` naming the file and the key path."""
    return load(RigFile, path).rig()


def write_time_series(path, data: TimeSeries) -> None:
    """Write ``t, xv, xp, P1, P2`` as CSV (SI units)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(REQUIRED_COLUMNS)
        for row in zip(data.t, data.xv, data.xp, data.P1, data.P2):
            w.writerow([repr(float(v)) for v in row])
