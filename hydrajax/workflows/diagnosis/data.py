"""Reading and checking diagnosis inputs: time-series CSV files (data, refused with
:class:`~hydrajax.io.errors.DataError`) and rig TOML files (configuration, refused
with :class:`~hydrajax.io.schema.ConfigError`).

Every refusal names the file, the column or key path, and the problem.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, StrictStr, ValidationInfo, field_validator, model_validator

from ...io.cells import finite_number
from ...io.errors import DataError
from ...io.logger_files import FORMATS, LoggedChannel, is_logger_file, read_logged
from ...io.schema import Quantity, Strict, load
from ...units import factor
from .rig import (
    COMMAND_BETWEEN_SAMPLES,
    DEFAULT_FIT,
    FRICTION_VELOCITY,
    LEAKAGE_GAIN,
    RIG_PARAMETERS,
    Rig,
)
from .records import (
    CHANNEL_OF_COLUMN,
    COMMAND_COLUMNS,
    COMMAND_UNITS,
    DEFAULT_SIGMA,
    MEASURED_COLUMNS,
    TimeSeries,
)

#: A record's columns: time, the command (exactly one of them) and the measured
#: channels (at least one of them).
TIME_COLUMN = "t"
COLUMNS = (TIME_COLUMN,) + COMMAND_COLUMNS + MEASURED_COLUMNS
#: The SI unit of each column.
COLUMN_UNITS = {"t": "s", **COMMAND_UNITS, "xp": "m", "P1": "Pa", "P2": "Pa", "Q": "m^3/s",
                "F": "N"}
#: What each column is, for messages.
COLUMN_MEANINGS = {"t": "t [s]", "xv": "xv [m] (spool position)", "i": "i [A] (valve current)",
                   "xp": "xp [m]", "P1": "P1 [Pa]", "P2": "P2 [Pa]",
                   "Q": "Q [m^3/s] (flow from the valve's A port into chamber 1)",
                   "F": "F [N] (rod force)"}
#: A run of at least this many equal samples at a channel's extreme is a clipped
#: transducer (noise never repeats a value that often, least of all at its extreme).
CLIP_RUN = 3
#: More than this share of a channel clipped is refused: the transducer is saturated
#: (or dead), not clipping at peaks.
CLIP_SHARE_MAX = 0.5
#: A logger file's sample interval may differ from the median by this fraction.
UNIFORM_TIME_TOLERANCE = 1e-3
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
#: A measured flow beyond this multiple of the valve's largest, α L √(P_S − P_R)
#: (fully open at the whole supply drop), or a rod force beyond this multiple of
#: P_S times the larger piston area, is refused.
FLOW_FORCE_CEILING_FACTOR = 2.0


def read_time_series(path, rig: Rig | None = None, *, channels=None,
                     drop_bad_rows: bool = False) -> TimeSeries:
    """Read ``t``, the command ``xv`` [m] or ``i`` [A] and some of ``xp, P1, P2, Q, F`` (SI;
    :func:`record_columns`) from a CSV with a header row (extra columns are
    ignored), or from a ``.mat``, HDF5 or TDMS file through the rig file's
    ``channels`` table (:class:`ChannelsTable`; the time base from the file, see
    :mod:`hydrajax.io.logger_files`, and it must be uniform).

    Refused: missing columns, unreadable or non-finite numbers, time not strictly
    increasing (non-monotone or duplicated), fewer than ``MIN_SAMPLES`` rows. Given the
    ``rig``, also values no rig can produce — a position beyond its stroke
    (|xp| > S/2 + :data:`STROKE_MARGIN` S), a pressure below vacuum
    (:data:`PRESSURE_FLOOR`) or above :data:`PRESSURE_CEILING_FACTOR` P_S, a flow or
    a rod force beyond :data:`FLOW_FORCE_CEILING_FACTOR` times the rig's largest — naming the
    first such row and how many there are, and pressures that look like bar (all
    |P| < 1000 while P_S > 1e5 Pa).

    ``drop_bad_rows``: rows with an empty or non-finite (NaN, inf) cell in a required
    column — a logger's dropouts — are skipped instead of refused; their file lines
    (sample numbers, from 0, in a logger file) are in ``TimeSeries.dropped_lines``.
    Unreadable text is refused either way."""
    path = Path(path)
    if is_logger_file(path):
        cols, lines, dropped, where = _read_logger_file(path, channels, drop_bad_rows)
    else:
        cols, lines, dropped = _read_csv(path, drop_bad_rows)
        where = lambda k, c: f"{path}, line {lines[k]}, column {c!r}"  # noqa: E731
    n = lines.size
    if n < MIN_SAMPLES:
        kept = f" after dropping {len(dropped)} bad rows" if dropped else ""
        raise DataError(f"{path}: only {n} data rows{kept}; at least {MIN_SAMPLES} are needed to "
                        "calibrate the baseline and test candidates")
    dt = np.diff(cols["t"])
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        what = "duplicated" if dt[k] == 0 else "decreasing (non-monotone)"
        raise DataError(f"{where(k + 1, 't')}: time {float(cols['t'][k + 1])!r} "
                        f"is {what} after {float(cols['t'][k])!r}; t must be strictly increasing")
    if rig is not None:
        _check_physical_range(path, cols, where, rig)
    return TimeSeries(cols["t"], cols.get("xv"), cols.get("xp"), cols.get("P1"), cols.get("P2"),
                      source=str(path), dropped_lines=tuple(dropped), i=cols.get("i"),
                      Q=cols.get("Q"), F=cols.get("F"))


def record_columns(present, where: str) -> list[str]:
    """``present`` (columns of :data:`COLUMNS`, in that order) when they make a record:
    ``t``, exactly one command column and at least one measured channel; else
    :class:`DataError` naming ``where`` and what is expected."""
    commands = " or ".join(map(repr, COMMAND_COLUMNS))
    expected = (f"expected {TIME_COLUMN!r}, one command column ({commands}) "
                f"and at least one of {list(MEASURED_COLUMNS)}: "
                + ", ".join(COLUMN_MEANINGS[c] for c in COLUMNS))
    if TIME_COLUMN not in present:
        raise DataError(f"{where} has no time column {TIME_COLUMN!r}; {expected}")
    commands = [c for c in COMMAND_COLUMNS if c in present]
    if len(commands) != 1:
        what = "both" if commands else "neither"
        raise DataError(f"{where} has {what} of the command columns "
                        f"{list(COMMAND_COLUMNS)}; {expected}")
    if not any(c in present for c in MEASURED_COLUMNS):
        raise DataError(f"{where} has none of the measured channels {list(MEASURED_COLUMNS)}; "
                        f"{expected}")
    return list(present)


def with_clipping_masked(data: TimeSeries) -> TimeSeries:
    """``data`` with its clipped transducer samples listed in ``clipped`` (masked in
    every fit, :func:`~.records.time_series_channel`): runs of :data:`CLIP_RUN` or
    more equal values at the extreme of ``xp``, ``P1`` or ``P2``
    (:func:`clipped_samples`). More than :data:`CLIP_SHARE_MAX` of a channel so
    (a saturated or dead transducer) raises :class:`DataError`."""
    clipped, n = {}, data.t.size
    for c in data.measured:
        values = getattr(data, c)
        rows = clipped_samples(values)
        if rows.size > CLIP_SHARE_MAX * n:
            raise DataError(f"{data.source}, column {c!r}: {rows.size} of {n} samples sit at "
                            f"the channel's limit {float(values[rows[0]])!r} (runs of {CLIP_RUN} "
                            "or more equal values): the transducer is saturated or dead; "
                            f"expected at most {CLIP_SHARE_MAX:g} of the record clipped")
        if rows.size:
            clipped[c] = tuple(int(k) for k in rows)
    return dataclasses.replace(data, clipped=clipped)


def clipped_samples(values, run: int = CLIP_RUN) -> np.ndarray:
    """Row indices of ``values`` in runs of at least ``run`` consecutive samples equal
    to the channel's maximum or minimum — a transducer clipping at its range."""
    values = np.asarray(values, float)
    out = np.zeros(values.size, bool)
    for extreme in (np.max(values), np.min(values)):
        at = np.concatenate([[False], values == extreme, [False]])
        edges = np.flatnonzero(np.diff(at.astype(int)))
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start >= run:
                out[start:stop] = True
    return np.flatnonzero(out)


def _read_csv(path, drop_bad_rows):
    """(columns, file line of each row, dropped lines) of a CSV record."""
    try:
        with open(path, newline="") as f:
            table = [(line, r) for line, r in enumerate(csv.reader(f), start=1)
                     if any(c.strip() for c in r) or len(r) > 1]  # ",,,," is a dropout row
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    if not table:
        raise DataError(f"{path}: empty file; expected a header row: t, a command column "
                        f"(xv or i) and some of {list(MEASURED_COLUMNS)}")
    header = [h.strip() for h in table[0][1]]
    present = record_columns([c for c in COLUMNS if c in header], f"{path}: the header {header}")
    index = [header.index(c) for c in present]
    values, lines, dropped = [], [], []
    for line, row in table[1:]:
        cells = [row[i].strip() if i < len(row) else "" for i in index]
        if drop_bad_rows and any(_is_dropout(cell) for cell in cells):
            dropped.append(line)
            continue
        values.append([finite_number(cell, path, line, c, DataError)
                       for cell, c in zip(cells, present)])
        lines.append(line)
    cols = dict(zip(present, np.asarray(values, float).reshape(-1, len(present)).T))
    return cols, np.asarray(lines, int), dropped


def _read_logger_file(path, channels, drop_bad_rows):
    """(columns, sample number of each row, dropped samples, labeller) of a logger file."""
    if channels is None:
        raise DataError(f"{path}: a {FORMATS[path.suffix.lower()]} record needs a [channels] "
                        "table in the rig file naming the logged channel of the command (xv or "
                        "i) and of the measured channels (some of xp, P1, P2, Q, F), and "
                        "optionally t")
    wanted = channels.wanted()
    values, time = read_logged(path, wanted)
    if time is not None:
        values["t"] = time
    names = {c: f"channel {ch.name!r} ({c})" for c, ch in wanted.items()}
    names.setdefault("t", "the file's time base (t)")
    n = values["t"].size
    bad = np.zeros(n, bool)
    present = [c for c in COLUMNS if c in values]
    for c in present:
        finite = np.isfinite(values[c])
        if not finite.all() and not drop_bad_rows:
            k = int(np.argmin(finite))
            raise DataError(f"{path}, sample {k}, {names[c]}: {float(values[c][k])!r} is not a "
                            "finite number (a dropout; --drop-bad-rows skips such samples)")
        bad |= ~finite
    samples = np.flatnonzero(~bad)
    cols = {c: values[c][samples] for c in present}
    dt = np.diff(values["t"])
    if dt.size and np.all(dt > 0):
        median = float(np.median(dt))
        off = np.abs(dt - median) > UNIFORM_TIME_TOLERANCE * median
        if off.any():
            k = int(np.argmax(off))
            raise DataError(f"{path}, sample {k + 1}, {names['t']}: interval {float(dt[k])!r} s "
                            f"against the record's median {median!r} s; a logger record must "
                            f"have a uniform time base (within {UNIFORM_TIME_TOLERANCE:g} of "
                            "the interval)")
    return (cols, samples, [int(k) for k in np.flatnonzero(bad)],
            lambda k, c: f"{path}, sample {samples[k]}, {names[c]}")


def _is_dropout(cell: str) -> bool:
    """An empty cell, or one that reads as NaN or infinite."""
    if not cell:
        return True
    try:
        return not np.isfinite(float(cell))
    except ValueError:
        return False


def _check_physical_range(path, cols, where, rig: Rig) -> None:
    """Refuse values the rig cannot produce (see :func:`read_time_series`)."""
    if rig.PS > 1e5:
        for c in ("P1", "P2"):
            if c in cols and np.max(np.abs(cols[c])) < 1000.0:
                raise DataError(f"{path}, column {c!r}: all |{c}| < 1000 while P_S = "
                                f"{rig.PS:.4g} Pa; the pressures look like bar — give them in Pa")
    reach = rig.stroke / 2 + STROKE_MARGIN * rig.stroke
    ceiling = PRESSURE_CEILING_FACTOR * rig.PS
    ranges = {"xp": (-reach, reach, f"|xp| <= S/2 + {STROKE_MARGIN:g} S = {reach:.4g} m "
                                    f"(stroke S = {rig.stroke:.4g} m)", "m")}
    for c in ("P1", "P2"):
        ranges[c] = (PRESSURE_FLOOR, ceiling, f"{PRESSURE_FLOOR:.6g} Pa (vacuum) <= {c} <= "
                                              f"{PRESSURE_CEILING_FACTOR:g} P_S = {ceiling:.4g} Pa", "Pa")
    flow = FLOW_FORCE_CEILING_FACTOR * rig.alpha * rig.L * np.sqrt(rig.PS - rig.PR)
    force = FLOW_FORCE_CEILING_FACTOR * rig.PS * max(rig.A1, rig.A2)
    ranges["Q"] = (-flow, flow, f"|Q| <= {FLOW_FORCE_CEILING_FACTOR:g} alpha L sqrt(P_S - P_R) = "
                                f"{flow:.4g} m^3/s (the valve fully open)", "m^3/s")
    ranges["F"] = (-force, force, f"|F| <= {FLOW_FORCE_CEILING_FACTOR:g} P_S max(A1, A2) = "
                                  f"{force:.4g} N", "N")
    for c, (low, high, expected, unit) in ranges.items():
        if c not in cols:
            continue
        bad = np.flatnonzero((cols[c] < low) | (cols[c] > high))
        if bad.size:
            k = int(bad[0])
            more = f" ({bad.size} rows in all)" if bad.size > 1 else ""
            raise DataError(f"{where(k, c)}: {float(cols[c][k])!r} {unit} "
                            f"is outside what the rig can produce, expected {expected}{more}; "
                            "a glitch or a unit error — correct or remove the row")


def _known_fit_names(names: tuple[str, ...]) -> tuple[str, ...]:
    for n in names:
        if n not in RIG_PARAMETERS:
            raise ValueError(f"unknown parameter {n!r}; expected some of "
                             f"{sorted(RIG_PARAMETERS)}")
    return names


def _non_empty(name: str) -> str:
    if not name.strip():
        raise ValueError("expected the name of a logged channel, got an empty string")
    return name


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
    """``[valve]``: flow coefficient α, spool stroke L, and the rated current (the current
    that opens the spool to ±L; needed by records whose command is the current ``i``)."""

    alpha: Quantity("m^2/(s Pa^0.5)", gt=0)
    L: Quantity("m", gt=0)
    rated_current: Quantity("A", gt=0) | None = None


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
    """``[options]``: v_s of the smoothed Coulomb law, the start of the leakage gain k,
    and what the recorded command does between samples (``"spline"`` or ``"linear"``)."""

    friction_velocity: Quantity("m/s", gt=0) = FRICTION_VELOCITY
    leakage_gain: Quantity("1", ge=0) = LEAKAGE_GAIN
    command_between_samples: Literal[COMMAND_BETWEEN_SAMPLES] = "spline"  # type: ignore[valid-type]


class LoggedChannelEntry(Strict):
    """One entry of ``[channels]``: the logged channel's ``name`` in the file and the
    ``unit`` it is logged in (default: the column's SI unit)."""

    name: Annotated[StrictStr, AfterValidator(_non_empty)]
    unit: StrictStr | None = None


class ChannelsTable(Strict):
    """``[channels]``: which logged channel of a ``.mat``, HDF5 or TDMS record is each
    column, and in what unit (``xp = { name = "position", unit = "mm" }``). ``t`` is
    optional: without it the time base comes from the file
    (:mod:`hydrajax.io.logger_files`)."""

    t: LoggedChannelEntry | None = None
    xv: LoggedChannelEntry | None = None
    i: LoggedChannelEntry | None = None
    xp: LoggedChannelEntry | None = None
    P1: LoggedChannelEntry | None = None
    P2: LoggedChannelEntry | None = None
    Q: LoggedChannelEntry | None = None
    F: LoggedChannelEntry | None = None

    @model_validator(mode="after")
    def _a_record(self):
        present = [c for c in COLUMNS if c == TIME_COLUMN or getattr(self, c) is not None]
        try:
            record_columns(present, "the table")
        except DataError as e:
            raise ValueError(str(e)) from None
        return self

    @field_validator("t", "xv", "i", "xp", "P1", "P2", "Q", "F")
    @classmethod
    def _unit_of_the_right_dimension(cls, entry, info: ValidationInfo):
        c = info.field_name
        if entry is not None and entry.unit is not None:
            try:
                factor(entry.unit, COLUMN_UNITS[c])
            except Exception:
                kind = {"t": "time", "i": "current", "Q": "volume flow", "F": "force"}.get(
                    c, "length" if c.startswith("x") else "pressure")
                raise ValueError(f"unit = {entry.unit!r}: expected a unit of {kind} "
                                 f"(convertible to {COLUMN_UNITS[c]})") from None
        return entry

    def wanted(self) -> dict[str, LoggedChannel]:
        """The mapped columns as :class:`~hydrajax.io.logger_files.LoggedChannel`."""
        return {c: LoggedChannel(e.name, e.unit or COLUMN_UNITS[c], COLUMN_UNITS[c])
                for c in COLUMNS if (e := getattr(self, c)) is not None}


class NoiseTable(Strict):
    """``[noise]``: the standard deviation of each measured channel's noise (the weights
    of every fit and the noise floor of the held-out gap)."""

    xp: Quantity("m", gt=0) = DEFAULT_SIGMA["x_p"]
    P1: Quantity("Pa", gt=0) = DEFAULT_SIGMA["P_1"]
    P2: Quantity("Pa", gt=0) = DEFAULT_SIGMA["P_2"]
    Q: Quantity("m^3/s", gt=0) = DEFAULT_SIGMA["Q"]
    F: Quantity("N", gt=0) = DEFAULT_SIGMA["F"]

    def sigma(self) -> dict:
        """``{channel: σ}`` (channel names of :attr:`~.records.TimeSeries.channels`)."""
        return {CHANNEL_OF_COLUMN[c]: float(v) for c, v in self.model_dump().items()}


class RigFile(Strict):
    """A rig file: tables supply, valve, cylinder, load; optional fit, options,
    noise and channels (for records other than CSV). Quantities are SI numbers or
    strings with units (``PS = "100 bar"``)."""

    supply: SupplyTable
    valve: ValveTable
    cylinder: CylinderTable
    load: LoadTable
    fit: FitTable = FitTable()
    options: OptionsTable = OptionsTable()
    noise: NoiseTable = NoiseTable()
    channels: ChannelsTable | None = None

    def rig(self) -> Rig:
        return Rig(**self.supply.model_dump(), **self.valve.model_dump(),
                   **self.cylinder.model_dump(), **self.load.model_dump(),
                   fit=self.fit.parameters, **self.options.model_dump())


def read_rig(path) -> Rig:
    """The :class:`Rig` of a rig file (:class:`RigFile`); a problem raises
    :class:`~hydrajax.io.schema.ConfigError` naming the file and the key path."""
    return read_rig_file(path).rig()


def read_rig_file(path) -> RigFile:
    """The rig file (:class:`RigFile`) as validated; problems as :func:`read_rig`."""
    return load(RigFile, path)


def write_time_series(path, data: TimeSeries) -> None:
    """Write ``t``, the command (``xv`` or ``i``) and the measured channels of ``data``
    (:attr:`~.records.TimeSeries.measured`) as CSV (SI units)."""
    names = (TIME_COLUMN, data.command_column) + data.measured
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(getattr(data, c) for c in names)):
            w.writerow([repr(float(v)) for v in row])
