"""Reading and checking diagnosis inputs: time-series CSV files and rig TOML files.

Every refusal names the file, the column or key, and the problem.
"""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import numpy as np

from ...io.cells import finite_number
from ...io.errors import DataError
from .rig import DEFAULT_FIT, Rig
from .records import TimeSeries

REQUIRED_COLUMNS = ("t", "xv", "xp", "P1", "P2")
#: Fewer rows than this cannot support a baseline calibration plus candidates.
MIN_SAMPLES = 50


def read_time_series(path, *, supply_pressure=None) -> TimeSeries:
    """Read ``t, xv, xp, P1, P2`` (SI) from a CSV with a header row; extra columns are ignored.

    Refused: missing columns, unreadable or non-finite numbers, time not strictly
    increasing (non-monotone or duplicated), fewer than ``MIN_SAMPLES`` rows, and
    pressures that look like bar (all |P| < 1000 while ``supply_pressure`` > 1e5 Pa)."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            table = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    if not table:
        raise DataError(f"{path}: empty file; expected a header row with columns "
                        f"{list(REQUIRED_COLUMNS)}")
    header = [h.strip() for h in table[0]]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise DataError(f"{path}: missing column(s) {missing}; the header is {header}, expected "
                        f"at least {list(REQUIRED_COLUMNS)} (t [s], xv [m], xp [m], P1 [Pa], P2 [Pa])")
    cols = {}
    for c in REQUIRED_COLUMNS:
        i = header.index(c)
        vals = []
        for line, row in enumerate(table[1:], start=2):
            cell = row[i].strip() if i < len(row) else ""
            vals.append(finite_number(cell, path, line, c, DataError))
        cols[c] = np.asarray(vals)
    n = cols["t"].size
    if n < MIN_SAMPLES:
        raise DataError(f"{path}: only {n} data rows; at least {MIN_SAMPLES} are needed to "
                        "calibrate the baseline and test candidates")
    dt = np.diff(cols["t"])
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        what = "duplicated" if dt[k] == 0 else "decreasing (non-monotone)"
        raise DataError(f"{path}, line {k + 3}, column 't': time {float(cols['t'][k + 1])!r} is {what} "
                        f"after {float(cols['t'][k])!r}; t must be strictly increasing")
    if supply_pressure is not None and supply_pressure > 1e5:
        for c in ("P1", "P2"):
            if np.max(np.abs(cols[c])) < 1000.0:
                raise DataError(f"{path}, column {c!r}: all |{c}| < 1000 while P_S = "
                                f"{supply_pressure:.4g} Pa; the pressures look like bar — "
                                "give them in Pa")
    return TimeSeries(cols["t"], cols["xv"], cols["xp"], cols["P1"], cols["P2"],
                      source=str(path))


RIG_KEYS = {"supply": ("PS", "PR"), "valve": ("alpha", "L"),
            "cylinder": ("A1", "A2", "V10", "V20", "stroke", "beta"), "load": ("m", "b", "k")}


def read_rig(path) -> Rig:
    """A :class:`Rig` from a TOML file (tables supply, valve, cylinder, load, optional fit)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise DataError(f"{path}: not valid TOML ({e})") from None
    unknown = set(raw) - set(RIG_KEYS) - {"fit", "options"}
    if unknown:
        raise DataError(f"{path}: unknown table(s) {sorted(unknown)}; expected "
                        f"{sorted(RIG_KEYS) + ['fit', 'options']}")
    vals = {}
    for table, keys in RIG_KEYS.items():
        t = raw.get(table)
        if t is None:
            raise DataError(f"{path}: missing table [{table}] (keys {list(keys)}, SI units)")
        for k in keys:
            if k not in t:
                if table == "load" and k in ("b", "k"):
                    vals[k] = 0.0
                    continue
                if table == "supply" and k == "PR":
                    vals[k] = 0.0
                    continue
                raise DataError(f"{path}: [{table}] is missing key {k!r} (SI units)")
            v = t[k]
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise DataError(f"{path}: [{table}] {k} = {v!r} must be a number in SI units")
            vals[k] = float(v)
    fit = tuple(raw.get("fit", {}).get("parameters", DEFAULT_FIT))
    opts = raw.get("options", {})
    from ..._checks import ParameterError

    try:
        return Rig(**vals, fit=fit, **{k: float(v) for k, v in opts.items()
                                       if k in ("friction_velocity", "leakage_gain")})
    except ParameterError as e:
        raise DataError(f"{path}: {e}") from None


def write_time_series(path, data: TimeSeries) -> None:
    """Write ``t, xv, xp, P1, P2`` as CSV (SI units)."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(REQUIRED_COLUMNS)
        for row in zip(data.t, data.xv, data.xp, data.P1, data.P2):
            w.writerow([repr(float(v)) for v in row])
