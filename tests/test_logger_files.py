"""Records from the files test benches write (.mat, HDF5, TDMS) through the rig file's
``[channels]`` map: the same samples as the CSV of the same record, units converted,
the time base from the file; every problem named with file, channel and sample.

The files are written here with scipy.io, h5py and npTDMS directly; the expected
values are the record's SI samples (1 mm = 1e-3 m, 1 bar = 1e5 Pa, 1 ms = 1e-3 s
by definition)."""

import csv

import h5py
import numpy as np
import pytest
import scipy.io
from nptdms import ChannelObject, TdmsWriter

from hidden_effects import RIG_TOML
from hydrajax.faces.cli import main
from hydrajax.io import ConfigError, DataError
from hydrajax.workflows.diagnosis.data import read_rig, read_rig_file, read_time_series

N = 120
RATE = 500.0  # Hz


def _record():
    """SI samples of a plausible record: 2 ms steps from t = 0.1 s."""
    k = np.arange(N)
    t = 0.1 + k / RATE
    return {"t": t, "xv": 2e-4 * np.sin(2 * np.pi * 3 * t), "xp": 0.01 * np.sin(2 * np.pi * 2 * t),
            "P1": 5e6 + 1e5 * np.cos(7 * t), "P2": 4e6 - 1e5 * np.sin(5 * t)}


def _logged(si):
    """The same record in the units a logger might use: mm, bar, ms."""
    return {"time_ms": si["t"] * 1e3, "spool_mm": si["xv"] * 1e3, "pos_mm": si["xp"] * 1e3,
            "pA_bar": si["P1"] / 1e5, "pB_bar": si["P2"] / 1e5}


CHANNELS = """
[channels]
xv = { name = "%(prefix)sspool_mm", unit = "mm" }
xp = { name = "%(prefix)spos_mm", unit = "mm" }
P1 = { name = "%(prefix)spA_bar", unit = "bar" }
P2 = { name = "%(prefix)spB_bar", unit = "bar" }
"""
TIME = 't = { name = "%(prefix)stime_ms", unit = "ms" }\n'


def _rig(tmp_path, prefix="", time=True, extra=""):
    text = RIG_TOML + CHANNELS % {"prefix": prefix} + (TIME % {"prefix": prefix} if time else "")
    path = tmp_path / "rig.toml"
    path.write_text(text + extra)
    return path


def _csv_reference(tmp_path, si):
    path = tmp_path / "record.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(si)
        w.writerows(zip(*(map(repr, map(float, v)) for v in si.values())))
    return read_time_series(path, read_rig(_rig(tmp_path)))


def _write_tdms(path, logged, *, waveform=True):
    objs = []
    for name, values in logged.items():
        props = {"wf_increment": 1 / RATE, "wf_start_offset": 0.1} if waveform else {}
        objs.append(ChannelObject("bench", name, values, properties=props))
    with TdmsWriter(path) as w:
        w.write_segment(objs)


def _assert_same(got, ref):
    for c in ("t", "xv", "xp", "P1", "P2"):
        np.testing.assert_allclose(getattr(got, c), getattr(ref, c), rtol=1e-12, atol=0,
                                   err_msg=c)


@pytest.mark.parametrize("fmt", ["mat", "h5", "tdms"])
def test_each_format_reads_the_samples_of_the_csv(tmp_path, fmt):
    si = _record()
    ref = _csv_reference(tmp_path, si)
    logged = _logged(si)
    path = tmp_path / f"record.{fmt}"
    prefix = ""
    if fmt == "mat":
        scipy.io.savemat(path, {k: v.reshape(-1, 1) for k, v in logged.items()})  # columns
    elif fmt == "h5":
        with h5py.File(path, "w") as f:
            for k, v in logged.items():
                f[f"run1/{k}"] = v
        prefix = "run1/"
    else:
        _write_tdms(path, logged)
        prefix = "bench/"
    rig_file = read_rig_file(_rig(tmp_path, prefix))
    got = read_time_series(path, rig_file.rig(), channels=rig_file.channels)
    _assert_same(got, ref)


def test_time_base_from_the_file(tmp_path):
    si = _record()
    ref = _csv_reference(tmp_path, si)
    logged = _logged(si)
    del logged["time_ms"]
    tdms = tmp_path / "record.tdms"
    _write_tdms(tdms, logged)
    h5 = tmp_path / "record.h5"
    with h5py.File(h5, "w") as f:
        for k, v in logged.items():
            f[k] = v
        f["spool_mm"].attrs["sample_rate"] = RATE
        f["spool_mm"].attrs["t0"] = 0.1
    for path, prefix in ((tdms, "bench/"), (h5, "")):
        rig_file = read_rig_file(_rig(tmp_path, prefix, time=False))
        got = read_time_series(path, rig_file.rig(), channels=rig_file.channels)
        np.testing.assert_allclose(got.t, ref.t, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(got.xp, ref.xp, rtol=1e-12, atol=0)


def test_missing_channel_unit_and_time_base_are_named(tmp_path):
    si = _record()
    logged = _logged(si)
    mat = tmp_path / "record.mat"
    scipy.io.savemat(mat, {k: v for k, v in logged.items() if k != "pB_bar"})
    rig_file = read_rig_file(_rig(tmp_path))
    with pytest.raises(DataError, match=r"record\.mat: no channel 'pB_bar' \(mapped to P2\); "
                                        r"the file has \['pA_bar', 'pos_mm'"):
        read_time_series(mat, channels=rig_file.channels)
    # a .mat file has no time base of its own
    rig_file = read_rig_file(_rig(tmp_path, time=False))
    scipy.io.savemat(mat, logged)
    with pytest.raises(DataError, match=r"record\.mat: a \.mat record has no time base of its "
                                        r"own; map t"):
        read_time_series(mat, channels=rig_file.channels)
    # nor has a TDMS channel without waveform properties
    tdms = tmp_path / "record.tdms"
    _write_tdms(tdms, logged, waveform=False)
    rig_file = read_rig_file(_rig(tmp_path, "bench/", time=False))
    with pytest.raises(DataError, match=r"channel 'bench/spool_mm' has no waveform properties"):
        read_time_series(tdms, channels=rig_file.channels)
    # a record other than CSV needs the map
    with pytest.raises(DataError, match=r"record\.tdms: a tdms record needs a \[channels\] table"):
        read_time_series(tdms)


@pytest.mark.parametrize("entry, match", [
    ('{ name = "pos_mm", unit = "bar" }', r"rig\.toml: channels\.xp: unit = 'bar': expected "
                                          r"a unit of length \(convertible to m\)"),
    ('{ name = "pos_mm", unit = "furlongs_per_x" }', r"channels\.xp: unit = 'furlongs_per_x': "
                                                     r"expected"),
    ('{ name = "", unit = "mm" }', r"channels\.xp\.name"),
])
def test_bad_channel_map_names_file_and_key(tmp_path, entry, match):
    path = _rig(tmp_path)
    path.write_text(path.read_text().replace('xp = { name = "pos_mm", unit = "mm" }',
                                             f"xp = {entry}"))
    with pytest.raises(ConfigError, match=match):
        read_rig_file(path)


def test_non_uniform_time_base_and_dropouts(tmp_path):
    si = _record()
    logged = _logged(si)
    logged["time_ms"] = logged["time_ms"].copy()
    logged["time_ms"][40:] += 0.5  # a 2.5 ms interval among 2 ms ones
    h5 = tmp_path / "record.h5"
    with h5py.File(h5, "w") as f:
        for k, v in logged.items():
            f[k] = v
    rig_file = read_rig_file(_rig(tmp_path))
    with pytest.raises(DataError, match=r"record\.h5, sample 40, channel 'time_ms' \(t\): "
                                        r"interval 0\.0025\d* s against the record's median "
                                        r"0\.002\d* s; a logger record must have a uniform"):
        read_time_series(h5, channels=rig_file.channels)
    logged = _logged(si)
    logged["pA_bar"] = logged["pA_bar"].copy()
    logged["pA_bar"][[7, 30]] = np.nan
    with h5py.File(h5, "w") as f:
        for k, v in logged.items():
            f[k] = v
    with pytest.raises(DataError, match=r"sample 7, channel 'pA_bar' \(P1\): nan is not a "
                                        r"finite number \(a dropout; --drop-bad-rows"):
        read_time_series(h5, channels=rig_file.channels)
    got = read_time_series(h5, channels=rig_file.channels, drop_bad_rows=True)
    assert got.dropped_lines == (7, 30) and got.t.size == N - 2
    np.testing.assert_allclose(got.t, np.delete(si["t"], [7, 30]), rtol=1e-12)


def test_the_command_reads_a_tdms_record_through_the_rig_file(tmp_path, capsys):
    # a glitch at sample 9 is refused before anything compiles, named by sample and channel:
    # the command passed the rig file's channel map to the reader
    logged = _logged(_record())
    logged["pos_mm"] = logged["pos_mm"].copy()
    logged["pos_mm"][9] = 1e6  # 1 km
    tdms = tmp_path / "record.tdms"
    _write_tdms(tdms, logged)
    rig = _rig(tmp_path, "bench/")
    assert main(["diagnose", str(tdms), "--rig", str(rig), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert (f"{tdms}, sample 9, channel 'bench/pos_mm' (xp): 1000.0 m is outside what the rig "
            "can produce") in err
    assert not (tmp_path / "out").exists()
