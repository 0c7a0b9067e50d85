"""Records in the files test benches write: MATLAB ``.mat``, HDF5 and NI TDMS.

    values, time = read_logged(path, {"xp": LoggedChannel("position", "mm", "m"), ...})

Each wanted quantity names the channel as the file logs it and the unit it is
logged in; the values come back converted to SI (pint, :mod:`hydrajax.units`).
How a channel is named, and where the time base comes from, per format:

* ``.mat`` (``scipy.io.loadmat``; MATLAB v7.3 files are HDF5 and are read as
  such): a variable name. The time base is a logged channel (map ``t``).
* ``.h5``, ``.hdf5``: a dataset path (``"run1/position"``). The time base is a
  logged channel, or else the attribute ``dt`` [s] or ``sample_rate`` [Hz] of the
  first wanted dataset, with ``t0`` [s] (default 0).
* ``.tdms`` (npTDMS): ``"group/channel"``. The time base is a logged channel, or
  else the waveform properties (``wf_increment``, ``wf_start_offset``) of the first
  wanted channel.

The readers are optional dependencies (``pip install 'hydrajax[records]'``); a
missing one is named in the error. Every problem raises
:class:`~hydrajax.io.errors.DataError` naming the file and the channel.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import numpy as np

from ..units import factor
from .errors import DataError

#: File suffixes (lower case) -> format name.
FORMATS = {".mat": "mat", ".h5": "hdf5", ".hdf5": "hdf5", ".tdms": "tdms"}
_READERS = {"mat": "scipy", "hdf5": "h5py", "tdms": "nptdms"}


@dataclasses.dataclass(frozen=True)
class LoggedChannel:
    """A quantity as a file logs it: the channel's ``name`` in the file, the ``unit``
    it is logged in, and the SI unit ``si`` to convert it to."""

    name: str
    unit: str
    si: str


def is_logger_file(path) -> bool:
    """Whether ``path`` has one of the suffixes of :data:`FORMATS`."""
    return Path(path).suffix.lower() in FORMATS


def read_logged(path, wanted: dict[str, LoggedChannel]) -> tuple[dict[str, np.ndarray],
                                                               np.ndarray | None]:
    """The ``wanted`` channels of the record ``path`` in SI, and its time base [s]
    (``None`` when ``"t"`` is not wanted and the file has none; see the module
    docstring). All channels must have the same length."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise DataError(f"{path}: unknown record format {path.suffix!r}; expected CSV or one of "
                        f"{sorted(FORMATS)}")
    if not path.exists():
        raise DataError(f"{path}: no such file")
    module = _READERS[fmt]
    try:
        importlib.import_module(module)
    except ImportError:
        raise DataError(f"{path}: reading {fmt} records needs the package {module!r}: "
                        "pip install 'hydrajax[records]'") from None
    if fmt == "mat":
        raw, time = _read_mat(path, wanted)
    elif fmt == "hdf5":
        raw, time = _read_hdf5(path, wanted)
    else:
        raw, time = _read_tdms(path, wanted)
    values = {}
    for key, ch in wanted.items():
        a = np.asarray(raw[key], dtype=float)
        if a.ndim != 1 and a.size == max(a.shape, default=0):
            a = a.ravel()  # a MATLAB row or column vector
        if a.ndim != 1:
            raise DataError(f"{path}: channel {ch.name!r} ({key}) has shape {a.shape}; "
                            "expected one value per sample (a vector)")
        values[key] = a * factor(ch.unit, ch.si)
    lengths = {key: a.size for key, a in values.items()}
    if time is not None:
        lengths["time base"] = time.size
    if len(set(lengths.values())) > 1:
        raise DataError(f"{path}: channels of different lengths {lengths}; expected one sample "
                        "of each channel per time step")
    return values, time


def _missing(path, ch: LoggedChannel, key: str, present) -> DataError:
    shown = sorted(present)
    more = f" and {len(shown) - 20} more" if len(shown) > 20 else ""
    return DataError(f"{path}: no channel {ch.name!r} (mapped to {key}); the file has "
                     f"{shown[:20]}{more}")


def _read_mat(path, wanted):
    import scipy.io

    try:
        data = scipy.io.loadmat(path, squeeze_me=True)
    except NotImplementedError:  # MATLAB v7.3: an HDF5 file
        return _read_hdf5(path, wanted, time_attributes=False)
    except Exception as err:
        raise DataError(f"{path}: not a readable MATLAB file ({err})") from None
    present = [k for k in data if not k.startswith("__")]
    raw = {}
    for key, ch in wanted.items():
        if ch.name not in present:
            raise _missing(path, ch, key, present)
        raw[key] = data[ch.name]
    if "t" not in wanted:
        raise DataError(f"{path}: a .mat record has no time base of its own; map t to the "
                        "variable that holds the sample times")
    return raw, None


def _read_hdf5(path, wanted, *, time_attributes=True):
    import h5py

    try:
        f = h5py.File(path, "r")
    except Exception as err:
        raise DataError(f"{path}: not a readable HDF5 file ({err})") from None
    with f:
        present = []
        f.visititems(lambda name, obj: present.append(name) if isinstance(obj, h5py.Dataset)
                     else None)
        raw = {}
        for key, ch in wanted.items():
            obj = f.get(ch.name)
            if not isinstance(obj, h5py.Dataset):
                raise _missing(path, ch, key, present)
            raw[key] = obj[()]
        if "t" in wanted:
            return raw, None
        first = next(iter(wanted.values()))
        attrs = f[first.name].attrs
        if time_attributes and ("dt" in attrs or "sample_rate" in attrs):
            dt = float(attrs["dt"]) if "dt" in attrs else 1.0 / float(attrs["sample_rate"])
            if not (np.isfinite(dt) and dt > 0):
                raise DataError(f"{path}: dataset {first.name!r}: time step {dt!r} s from its "
                                "attributes; expected a positive number")
            n = np.size(raw[next(iter(wanted))])
            return raw, float(attrs.get("t0", 0.0)) + dt * np.arange(n)
    raise DataError(f"{path}: no time base: map t to the dataset of sample times, or give the "
                    f"dataset {first.name!r} an attribute dt [s] or sample_rate [Hz]")


def _read_tdms(path, wanted):
    import nptdms

    try:
        f = nptdms.TdmsFile.read(path)
    except Exception as err:
        raise DataError(f"{path}: not a readable TDMS file ({err})") from None
    channels = {f"{g.name}/{c.name}": c for g in f.groups() for c in g.channels()}
    raw = {}
    for key, ch in wanted.items():
        if ch.name not in channels:
            raise _missing(path, ch, key, channels)
        raw[key] = channels[ch.name][:]
    if "t" in wanted:
        return raw, None
    first = next(iter(wanted.values()))
    try:
        time = np.asarray(channels[first.name].time_track(), float)
    except KeyError:
        raise DataError(f"{path}: channel {first.name!r} has no waveform properties "
                        "(wf_increment); map t to the channel of sample times") from None
    return raw, time
